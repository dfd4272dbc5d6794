# Tool installs shared by the run command (./demo.sh) and the test script (tests/run.sh), so that
# CI on a fresh machine proves the run command's installs. Sourced, not run. Each function installs
# a pinned version only when it is missing (or another version is installed), so a second run does
# nothing. Needs only rustup and crates.io.
#
#   ensure_wasm_target    rustup target wasm32-unknown-unknown
#   ensure_wasm_bindgen   wasm-bindgen-cli at the Cargo.lock version of wasm-bindgen (Trunk.toml
#                         has `offline = true`, so trunk never downloads it itself)
#   ensure_trunk          trunk $TRUNK_VERSION
#   ensure_app_tools      all three: what `trunk build --release` needs
#   ensure_wasm_pack      wasm-pack $WASM_PACK_VERSION (the core crate's browser tests; not the run command)

# The trunk release the project is built and tested with.
TRUNK_VERSION=0.21.14
# The wasm-pack release `wasm-pack test --headless --chrome --release core` is run with.
WASM_PACK_VERSION=0.15.1

# Tools `cargo install` put in $CARGO_HOME/bin come first; rustup's cargo may live in ~/.cargo/bin.
export PATH="${CARGO_HOME:-$HOME/.cargo}/bin:$HOME/.cargo/bin:$PATH"

# One progress line per step, so that a person can follow a long first run.
step() { printf '\n== %s\n' "$*"; }

# The version field of package $1 in Cargo.lock (empty if the lockfile has no such package).
lock_version() {
  awk -v name="$1" '$0 == "name = \"" name "\"" { getline; gsub(/"/, "", $3); print $3; exit }' Cargo.lock
}

ensure_wasm_target() {
  if rustup target list --installed | grep -qx wasm32-unknown-unknown; then
    echo "wasm32-unknown-unknown target: installed"
  else
    step "rustup target add wasm32-unknown-unknown"
    rustup target add wasm32-unknown-unknown
  fi
}

ensure_wasm_bindgen() {
  local want pinned
  want=$(lock_version wasm-bindgen)
  if [ -z "$want" ]; then
    echo "Cargo.lock has no wasm-bindgen package; run from the repository root" >&2
    return 1
  fi
  pinned=$(awk -F'"' '/^wasm_bindgen *=/ { print $2 }' Trunk.toml)
  if [ "$pinned" != "$want" ]; then
    echo "Trunk.toml pins wasm_bindgen = \"$pinned\" but Cargo.lock has wasm-bindgen $want; make them equal" >&2
    return 1
  fi
  if [ "$(wasm-bindgen --version 2>/dev/null | awk '{print $2}')" = "$want" ] &&
    [ "$(wasm-bindgen-test-runner --version 2>/dev/null | awk '{print $2}')" = "$want" ]; then
    echo "wasm-bindgen-cli $want: installed"
  else
    # Not --locked: the crate's own lockfile of 0.2.130 names a webpki-roots release that
    # crates.io does not offer (cargo refuses it); its dependency ranges resolve fine.
    step "cargo install wasm-bindgen-cli@$want (the Cargo.lock version; a few minutes, once)"
    cargo install "wasm-bindgen-cli@$want"
  fi
}

ensure_trunk() {
  if [ "$(trunk --version 2>/dev/null | awk '{print $2}')" = "$TRUNK_VERSION" ]; then
    echo "trunk $TRUNK_VERSION: installed"
  else
    step "cargo install --locked trunk@$TRUNK_VERSION (several minutes, once)"
    cargo install --locked "trunk@$TRUNK_VERSION"
  fi
}

ensure_app_tools() {
  ensure_wasm_target
  ensure_wasm_bindgen
  ensure_trunk
}

ensure_wasm_pack() {
  if [ "$(wasm-pack --version 2>/dev/null | awk '{print $2}')" = "$WASM_PACK_VERSION" ]; then
    echo "wasm-pack $WASM_PACK_VERSION: installed"
  else
    step "cargo install --locked wasm-pack@$WASM_PACK_VERSION (a few minutes, once)"
    cargo install --locked "wasm-pack@$WASM_PACK_VERSION"
  fi
}
