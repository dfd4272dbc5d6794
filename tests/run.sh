#!/usr/bin/env bash
# Runs every SceneRisk check on a fresh machine: installs the tools it needs (the wasm target,
# wasm-bindgen-cli pinned to Cargo.lock and trunk, through tests/tools.sh as ./demo.sh does;
# Debian chromium + chromium-driver), then formatting, clippy, the native tests, the WebAssembly
# tests in headless Chromium, the run command (tests/demo_check.sh) and the end-to-end tests.
set -euo pipefail
cd "$(dirname "$0")/.."

# One warm target dir per toolchain, outside the clone (cargo's fingerprints keep it correct when
# Cargo.lock changes, and dependency builds stay cached across lockfile updates).
toolchain=$(rustc -V | tr -c 'a-zA-Z0-9.\n' '-')
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/scenerisk/target-$toolchain}"
# The run command's installs (step, ensure_app_tools): the same code ./demo.sh runs.
# shellcheck source=tests/tools.sh
source tests/tools.sh

as_root() { if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi; }

install_tools() {
  ensure_app_tools
  ensure_wasm_pack
  if [ ! -x /usr/bin/chromium ] || [ ! -x /usr/bin/chromedriver ]; then
    step "apt-get install chromium chromium-driver"
    as_root apt-get update -qq
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver
  fi
}

# A throw-away PostgreSQL cluster on loopback for the server's test suite.
start_postgres() {
  if ! ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1; then
    step "apt-get install postgresql"
    as_root apt-get update -qq
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql
  fi
  local bin port=54329
  bin=$(ls -d /usr/lib/postgresql/*/bin | sort -V | tail -n 1)
  PGDATA_DIR=$(mktemp -d /tmp/scenerisk-pg.XXXXXX)
  as_pg() { if [ "$(id -u)" -eq 0 ]; then su postgres -s /bin/sh -c "$*"; else sh -c "$*"; fi; }
  [ "$(id -u)" -eq 0 ] && chown postgres "$PGDATA_DIR"
  as_pg "$bin/initdb -D $PGDATA_DIR -A trust -U postgres" >/dev/null
  as_pg "$bin/pg_ctl -D $PGDATA_DIR -l $PGDATA_DIR/server.log -w -o '-p $port -k $PGDATA_DIR -c listen_addresses=127.0.0.1' start" >/dev/null
  PG_STOP="$bin/pg_ctl -D $PGDATA_DIR -m immediate stop"
  trap 'as_pg "$PG_STOP" >/dev/null 2>&1 || true; rm -rf "$PGDATA_DIR"' EXIT
  export SCENERISK_TEST_POSTGRES_URL="postgres://postgres@127.0.0.1:$port/postgres"
}

install_tools

step "cargo fmt --check"
cargo fmt --all -- --check

step "cargo clippy"
cargo clippy --workspace --all-targets -- -D warnings

step "native tests (server on SQLite)"
cargo test --workspace

step "server tests on PostgreSQL"
start_postgres
cargo test --workspace --test api --test limits --test serve --test shared_postgres

step "three server processes on one PostgreSQL, one killed with SIGKILL mid-load"
cargo run --release -q -p scenerisk-server --example loadtest -- \
  --database-url "$SCENERISK_TEST_POSTGRES_URL" --processes 3 --kill-one --annotators 20 --submissions 3000

step "the same with 1 s leases and raters who stay away past them (k = 2): late ratings never push a clip beyond k"
cargo run --release -q -p scenerisk-server --example loadtest -- \
  --database-url "$SCENERISK_TEST_POSTGRES_URL" --processes 3 --kill-one --annotators 20 --submissions 3000 \
  --overlap 2 --lease-seconds 1 --away 0.03

step "hostile clients against one server on SQLite (600 slow bodies, 600 idle sockets, a join flood, dashboards over 3,000 clips x 1,500 annotators) while 50 annotators rate: nothing lost, nothing beyond k"
cargo run --release -q -p scenerisk-server --example loadtest -- --annotators 50 --submissions 3000 --hostile --big-campaign

step "one server on SQLite with 1 s leases and raters who stay away past them (k = 2): nothing beyond k"
cargo run --release -q -p scenerisk-server --example loadtest -- --annotators 20 --submissions 2000 \
  --overlap 2 --lease-seconds 1 --away 0.05

# The README's command: every browser test of core in one release build (its wasm32 dev-dependency on
# itself turns on `wgpu`): scene graphs, the default model against the native golden risk, and the
# model on WebGPU (SwiftShader, a software GPU) against the CPU. `--mode no-install` uses the
# wasm-bindgen-cli installed above instead of downloading one.
step "core in headless Chromium: scene graphs, the default model vs the native golden risk, WebGPU (SwiftShader) vs CPU"
CHROMEDRIVER=/usr/bin/chromedriver WASM_BINDGEN_TEST_TIMEOUT=300 \
  wasm-pack test --headless --chrome --chromedriver /usr/bin/chromedriver --release --mode no-install core

step "web app: playwright-core via npm ci"
(cd tests/e2e && npm ci --no-audit --no-fund)

step "web app: WebAssembly tests in headless Chromium"
CHROMEDRIVER=/usr/bin/chromedriver WASM_BINDGEN_TEST_TIMEOUT=180 \
  CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER=wasm-bindgen-test-runner \
  cargo test --release -p scenerisk-app --target wasm32-unknown-unknown

step "web app: clippy for wasm32"
cargo clippy --release -p scenerisk-app --target wasm32-unknown-unknown -- -D warnings
cargo clippy --release -p scenerisk-webgpu --target wasm32-unknown-unknown -- -D warnings

step "run command: ./demo.sh builds and serves; the page, its wasm and the model as a browser gets them"
./tests/demo_check.sh

step "web app: end-to-end (the run command's build of both modules and the server, playwright-core + chromium, WebGPU on demand)"
SKIP_TRUNK=1 SCENERISK_BIN="$CARGO_TARGET_DIR/release/scenerisk" ./tests/e2e.sh

step "all checks passed"
