//! The one place that picks burn's backend: Flex, burn's pure-Rust CPU backend (also on wasm32),
//! and, with the `wgpu` feature only (the web app's separately fetched WebGPU module), WebGPU.
//!
//! Nothing else in the model names a backend. On WebGPU read results with `into_data_async`.

use std::cell::Cell;
use std::sync::{Mutex, MutexGuard, PoisonError};

use burn::prelude::Device;

/// Held by the thread that has seeded burn's RNG and is drawing from it (see [`HeldDevice`]).
static RNG_HOLDER: Mutex<()> = Mutex::new(());

thread_local! {
    /// How many [`HeldDevice`] values this thread has alive (the outermost one holds `RNG_HOLDER`).
    static HELD_HERE: Cell<usize> = const { Cell::new(0) };
}

/// A device whose RNG this thread holds until the value is dropped.
///
/// burn's CPU backend keeps one RNG for the whole process, and burn-autodiff 0.22 can lose a
/// gradient when two threads train at once (tracel-ai/burn#5573). Every draw from that RNG (model
/// initialisation, a training run with its dropout masks, loading a model file) happens while
/// holding a `HeldDevice`, so two seeded computations in one process (tests run on threads) take
/// turns and each gives the numbers it gives alone. A thread may hold several at once.
pub struct HeldDevice {
    device: Device,
    _outermost: Option<MutexGuard<'static, ()>>,
}

impl std::ops::Deref for HeldDevice {
    type Target = Device;

    fn deref(&self) -> &Device {
        &self.device
    }
}

impl Drop for HeldDevice {
    fn drop(&mut self) {
        HELD_HERE.with(|n| n.set(n.get() - 1));
    }
}

/// `device`'s RNG, held by this thread (waiting for another thread to let go of it), unseeded.
pub fn held(device: Device) -> HeldDevice {
    let outermost = (HELD_HERE.with(Cell::get) == 0)
        // A thread that panicked while holding the RNG left nothing that a reseed does not reset.
        .then(|| RNG_HOLDER.lock().unwrap_or_else(PoisonError::into_inner));
    HELD_HERE.with(|n| n.set(n.get() + 1));
    HeldDevice {
        device,
        _outermost: outermost,
    }
}

/// `device`'s RNG, held by this thread and seeded with `seed`.
pub fn seeded(device: Device, seed: u64) -> HeldDevice {
    let held = held(device);
    held.seed(seed);
    held
}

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
