//! The one place that picks burn's backend: Flex, burn's pure-Rust CPU backend (also on wasm32).
//!
//! An application that wants WebGPU builds its own `Device` and passes it to the model; nothing
//! else in the model names a backend.

use burn::prelude::Device;

/// The device inference runs on by default.
pub fn inference_device() -> Device {
    Device::flex()
}

/// The device training runs on: the inference device with autodiff.
#[cfg(feature = "train")]
pub fn training_device() -> Device {
    inference_device().autodiff()
}
