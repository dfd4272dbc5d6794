//! The WebGPU build of the risk model, a second wasm module (Trunk `data-type="worker"` link, so
//! the page does not load it) that the web app imports only when the user asks for WebGPU.

#[cfg(target_arch = "wasm32")]
mod exports;

fn main() {}
