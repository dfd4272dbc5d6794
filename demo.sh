#!/usr/bin/env bash
# The run command: on a machine with rustup (and crates.io), installs what is missing — the
# wasm32 target, wasm-bindgen-cli at the Cargo.lock version, trunk, all pinned (tests/tools.sh,
# the same code tests/run.sh installs with) — builds the web app (`trunk build --release`, only
# when its sources changed) and the server (release), and runs `scenerisk serve --demo`.
# Arguments go to `serve` (e.g. `--addr 0.0.0.0:8080`, `--data-dir DIR`); `--build-only` as the
# first argument installs and builds, then prints the server binary's path instead of serving.
# The first run takes a while (tool installs and two builds); a second one starts in seconds.
set -euo pipefail
cd "$(dirname "$0")"
# shellcheck source=tests/tools.sh
source tests/tools.sh

build_only=0
if [ "${1:-}" = --build-only ]; then
  build_only=1
  shift
fi
started=$SECONDS

step "tools (installed only when missing)"
ensure_app_tools

# dist/index.html is written last by a successful trunk build: the app is up to date while no
# source of it is newer.
app_sources=(index.html Trunk.toml Cargo.toml Cargo.lock app core public)
if [ -f dist/index.html ] && [ -z "$(find "${app_sources[@]}" -newer dist/index.html -print -quit)" ]; then
  step "web app: dist/ is up to date with its sources (no trunk build)"
else
  step "web app: trunk build --release (WebAssembly; the first build takes many minutes)"
  trunk build --release
fi

step "server: cargo build --release -p scenerisk"
cargo build --release --locked -p scenerisk
target_dir=$(cargo metadata --no-deps --format-version 1 | sed -n 's/.*"target_directory":"\([^"]*\)".*/\1/p')
bin="$target_dir/release/scenerisk"
[ -x "$bin" ] || { echo "the server binary is not at $bin" >&2; exit 1; }

if [ "$build_only" = 1 ]; then
  step "built in $((SECONDS - started)) s"
  echo "$bin"
  exit 0
fi
step "scenerisk serve --demo $* (tools and builds took $((SECONDS - started)) s; Ctrl-C stops the server)"
exec "$bin" serve --demo "$@"
