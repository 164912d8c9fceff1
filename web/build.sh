#!/bin/sh
# Builds the browser demo: the library for wasm32 (the same kernels and graph code as
# native) and its JavaScript bindings into web/pkg/. Needs the wasm32-unknown-unknown target
# and wasm-bindgen-cli of the same version as the wasm-bindgen crate in Cargo.lock.
# Serve the repository root, then open /web/:  python3 -m http.server -d . 8000
set -eu
cd "$(dirname "$0")/.."
cargo rustc --lib --release --target wasm32-unknown-unknown --crate-type cdylib
wasm-bindgen --target web --no-typescript --out-dir web/pkg \
  target/wasm32-unknown-unknown/release/wgdepth.wasm
echo "built web/pkg/ ($(du -h web/pkg/wgdepth_bg.wasm | cut -f1) of wasm); serve the repository root and open /web/"
