#!/usr/bin/env bash
# End-to-end test of the web app: builds it (`trunk build --release`) and the server (release:
# it precompresses dist/ at start), starts
# `scenerisk serve` on a free port with a fresh data dir, runs tests/e2e/e2e.mjs (playwright-core
# driving /usr/bin/chromium), stops the server. Screenshots and numbers go to test-artifacts/.
# SCENERISK_BIN=path skips building the server; SKIP_TRUNK=1 reuses dist/.
set -euo pipefail
cd "$(dirname "$0")/.."
# Tools `cargo install` put in $CARGO_HOME/bin come first; rustup's cargo may live in ~/.cargo/bin.
export PATH="${CARGO_HOME:-$HOME/.cargo}/bin:$HOME/.cargo/bin:$PATH"
art="${ARTIFACTS:-$PWD/test-artifacts}"
mkdir -p "$art"

if [ "${SKIP_TRUNK:-0}" != 1 ]; then
  cargo fetch --locked
  trunk build --release
fi
# The page loads only the CPU module (hashed name); the WebGPU one is fetched on demand.
size() { printf '%s %s' "$(stat -c %s "$1")" "$(gzip -9 -c "$1" | wc -c)"; }
read -r raw gz <<< "$(size "$(ls dist/scenerisk-app-*_bg.wasm)")"
read -r gpu_raw gpu_gz <<< "$(size dist/scenerisk-webgpu_bg.wasm)"
echo "wasm payload: CPU module raw $raw bytes, gzip -9 $gz bytes; WebGPU module raw $gpu_raw, gzip -9 $gpu_gz"
printf '{"wasm_raw_bytes": %s, "wasm_gzip_bytes": %s, "webgpu_wasm_raw_bytes": %s, "webgpu_wasm_gzip_bytes": %s}\n' \
  "$raw" "$gz" "$gpu_raw" "$gpu_gz" > "$art/wasm-size.json"
[ "$gz" -le 1500000 ] || { echo "the page's CPU wasm module is $gz bytes gzip, over the 1.5 MB budget" >&2; exit 1; }

bin="${SCENERISK_BIN:-}"
if [ -z "$bin" ]; then
  cargo build --release -q -p scenerisk
  bin="${CARGO_TARGET_DIR:-target}/release/scenerisk"
fi
[ -d tests/e2e/node_modules/playwright-core ] || (cd tests/e2e && npm ci --no-audit --no-fund)

data=$(mktemp -d)
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
export SCENERISK_ADMIN_TOKEN="e2e-admin-$RANDOM$RANDOM"
"$bin" serve --data-dir "$data" --addr "127.0.0.1:$port" --dist dist > "$art/server.log" 2>&1 &
server=$!
trap 'kill "$server" 2>/dev/null; wait "$server" 2>/dev/null; rm -rf "$data"' EXIT
# The first start after a build compresses dist/ before it listens (minutes on 2 cores).
for _ in $(seq 3000); do
  curl -fsS "http://127.0.0.1:$port/" > /dev/null 2>&1 && break
  kill -0 "$server" 2>/dev/null || { echo "the server exited; its log:" >&2; cat "$art/server.log" >&2; exit 1; }
  sleep 0.1
done
BASE_URL="http://127.0.0.1:$port" ADMIN_TOKEN="$SCENERISK_ADMIN_TOKEN" ARTIFACTS="$art" SCENERISK_BIN="$bin" \
  node tests/e2e/e2e.mjs
BASE_URL="http://127.0.0.1:$port" ADMIN_TOKEN="$SCENERISK_ADMIN_TOKEN" ARTIFACTS="$art" node tests/e2e/dashboard.mjs
BASE_URL="http://127.0.0.1:$port" ADMIN_TOKEN="$SCENERISK_ADMIN_TOKEN" ARTIFACTS="$art" node tests/e2e/crowd.mjs
BASE_URL="http://127.0.0.1:$port" ARTIFACTS="$art" node tests/e2e/webgpu.mjs
