//! The one place that picks burn's backend: Flex, burn's pure-Rust CPU backend (also on wasm32),
//! and, with the `wgpu` feature only (the web app's separately fetched WebGPU module), WebGPU.
//!
//! Nothing else in the model names a backend. On WebGPU read results with `into_data_async`.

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

#[cfg(feature = "wgpu")]
thread_local! {
    /// The page's WebGPU device: burn's wgpu runtime can be initialised only once.
    static WEBGPU: std::cell::RefCell<Option<Device>> = const { std::cell::RefCell::new(None) };
}

/// The WebGPU (browser) or wgpu (native) device, initialised on first use; an error without an adapter.
#[cfg(feature = "wgpu")]
pub async fn webgpu_device() -> Result<Device, String> {
    if let Some(device) = WEBGPU.with(|d| d.borrow().clone()) {
        return Ok(device);
    }
    let device = Device::wgpu_options()
        .init_async()
        .await
        .map_err(|e| format!("no WebGPU device: {e}"))?;
    WEBGPU.with(|d| *d.borrow_mut() = Some(device.clone()));
    Ok(device)
}
