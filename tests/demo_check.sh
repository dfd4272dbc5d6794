#!/usr/bin/env bash
# Checks the run command end to end. Runs ./demo.sh (tool installs, app and server builds,
# `serve --demo`) on a free port with a fresh data dir; then, as a browser that accepts
# `br, gzip`, fetches the page (index.html, its script, wasm and style sheet), the default model
# and an app route with curl, and asserts the encodings, the cache headers (hashed assets
# immutable, the rest revalidated), a 304 for a revalidated index.html and model, and the page's
# bytes as sent (at most 1.5 MB). Then runs ./demo.sh again on the same data dir: no rebuild,
# nothing to compress, the stored admin token. Numbers go to test-artifacts/delivery.json.
set -euo pipefail
cd "$(dirname "$0")/.."
art="${ARTIFACTS:-$PWD/test-artifacts}"
mkdir -p "$art"
tmp=$(mktemp -d)
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
base="http://127.0.0.1:$port"
demo=
trap '[ -n "$demo" ] && kill "$demo" 2>/dev/null; wait 2>/dev/null; rm -rf "$tmp"' EXIT

fail() {
  echo "demo check: $*" >&2
  exit 1
}

# Starts ./demo.sh (its output shown and kept in $1) and waits until the demo campaign is printed.
start_demo() {
  local log=$1
  : > "$log"
  (exec env -u SCENERISK_ADMIN_TOKEN ./demo.sh --addr "127.0.0.1:$port" --data-dir "$tmp/data") > >(tee "$log") 2>&1 &
  demo=$!
  until grep -q '^  model demo:' "$log"; do
    kill -0 "$demo" 2>/dev/null || fail "./demo.sh stopped before serving (output above)"
    sleep 0.2
  done
}

stop_demo() {
  kill "$demo"
  wait "$demo" 2>/dev/null || true
  demo=
}

# GET $1 as a browser that accepts brotli and gzip (or $ACCEPT; more curl arguments after it);
# the body is kept as sent (not decoded) in $tmp/body, the headers in $tmp/headers; prints status
# and bytes.
fetch() {
  local url=$1
  shift
  curl -sS -o "$tmp/body" -D "$tmp/headers" -w '%{http_code} %{size_download}' \
    -H "Accept-Encoding: ${ACCEPT:-br, gzip}" "$@" "$base$url"
}

header() { awk -v h="$1" 'tolower($0) ~ "^" tolower(h) ":" { sub(/^[^:]*: */, ""); sub(/\r$/, ""); print; exit }' "$tmp/headers"; }

expect_header() {
  local url=$1 name=$2 want=$3 got
  got=$(header "$name")
  [ "$got" = "$want" ] || fail "$url: $name is '$got', expected '$want'"
}

# Fetches $1 and checks status 200, Content-Encoding $2 and Cache-Control $3; prints the bytes as sent.
check_asset() {
  local url=$1 encoding=$2 cache=$3 status bytes
  read -r status bytes <<< "$(fetch "$url")"
  [ "$status" = 200 ] || fail "$url: status $status"
  expect_header "$url" Content-Encoding "$encoding"
  expect_header "$url" Cache-Control "$cache"
  expect_header "$url" Vary accept-encoding
  echo "$bytes"
}

immutable='public, max-age=31536000, immutable'
revalidate='no-cache'

step() { printf '\n== %s\n' "$*"; }
now() { date +%s.%N; }
since() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }

step "first run of ./demo.sh (fresh data dir)"
first=$(now)
start_demo "$art/demo-first.log"
first_s=$(since "$first")
grep -q '^admin token: new, generated on this first start' "$art/demo-first.log" ||
  fail "the first start does not say that a new admin token was generated"

step "the page, its wasm and the model as a browser gets them ($base)"
curl -sS -o "$tmp/index.html" "$base/"
wasm=$(grep -o '/scenerisk-app-[0-9a-f]*_bg\.wasm' "$tmp/index.html" | head -n 1)
js=$(grep -o '/scenerisk-app-[0-9a-f]*\.js' "$tmp/index.html" | head -n 1)
css=$(grep -o '/styles-[0-9a-f]*\.css' "$tmp/index.html" | head -n 1)
[ -n "$wasm" ] && [ -n "$js" ] && [ -n "$css" ] || fail "index.html names no hashed wasm, script or style sheet"
html_b=$(check_asset / br "$revalidate")
last_modified=$(header Last-Modified)
[ -n "$last_modified" ] || fail "/: no Last-Modified"
wasm_b=$(check_asset "$wasm" br "$immutable")
expect_header "$wasm" Content-Type application/wasm
js_b=$(check_asset "$js" br "$immutable")
css_b=$(check_asset "$css" br "$immutable")
model_b=$(check_asset /models/default.srm br "$revalidate")
model_modified=$(header Last-Modified)
gzip_model_b=$(ACCEPT=gzip fetch /models/default.srm | awk '{print $2}')
expect_header /models/default.srm Content-Encoding gzip
check_asset /admin br "$revalidate" > /dev/null
expect_header /admin Content-Type text/html

read -r status _ <<< "$(fetch / -H "If-Modified-Since: $last_modified")"
[ "$status" = 304 ] || fail "revalidated /: status $status, expected 304"
expect_header / Cache-Control "$revalidate"
read -r status _ <<< "$(fetch /models/default.srm -H "If-Modified-Since: $model_modified")"
[ "$status" = 304 ] || fail "revalidated /models/default.srm: status $status, expected 304"

page_b=$((html_b + js_b + wasm_b + css_b))
raw_wasm=$(stat -c %s "dist${wasm}")
raw_model=$(stat -c %s dist/models/default.srm)
echo "bytes as sent (br): page $page_b (index.html $html_b, script $js_b, wasm $wasm_b of $raw_wasm, css $css_b);" \
  "model $model_b of $raw_model (gzip: $gzip_model_b); first ./demo.sh to the demo campaign: $first_s s"
[ "$page_b" -le 1500000 ] || fail "the page is $page_b bytes as sent, over the 1.5 MB budget"
stop_demo

step "second run of ./demo.sh (same data dir: nothing to install, build or compress)"
second=$(now)
start_demo "$art/demo-second.log"
second_s=$(since "$second")
for want in 'dist/ is up to date with its sources' 'precompressed (brotli, gzip) and up to date' '^admin token: stored'; do
  grep -q "$want" "$art/demo-second.log" || fail "second run: no line matching '$want'"
done
status=$(curl -sS -o /dev/null -w '%{http_code}' "$base/")
[ "$status" = 200 ] || fail "second run: / gives $status"
stop_demo
echo "second ./demo.sh to the demo campaign: $second_s s"

printf '{"page_bytes_sent": %s, "index_html_bytes_sent": %s, "script_bytes_sent": %s, "wasm_bytes_sent": %s, "wasm_raw_bytes": %s, "css_bytes_sent": %s, "model_bytes_sent": %s, "model_gzip_bytes_sent": %s, "model_raw_bytes": %s, "first_run_s": %s, "second_run_s": %s}\n' \
  "$page_b" "$html_b" "$js_b" "$wasm_b" "$raw_wasm" "$css_b" "$model_b" "$gzip_model_b" "$raw_model" "$first_s" "$second_s" \
  > "$art/delivery.json"
echo "demo check passed: $(cat "$art/delivery.json")"
