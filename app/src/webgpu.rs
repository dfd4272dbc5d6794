//! WebGPU on demand: the adapter check, the second (WebGPU) wasm module fetched only when the user
//! asks for it, and a panel that runs the model there. Any failure leaves the page on CPU.

use std::cell::RefCell;
use std::sync::Arc;

use leptos::prelude::*;
use leptos::task::spawn_local;
use scenerisk_core::Clip;
use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::*;

use crate::infer::{self, DEFAULT_MODEL_URL};

/// Where Trunk puts the WebGPU module's JS glue (`data-type="worker"`: the name is not hashed).
pub const MODULE_URL: &str = "/scenerisk-webgpu.js";
/// The backend name shown to users.
pub const BACKEND: &str = "WebGPU (burn wgpu)";

#[wasm_bindgen(inline_js = r#"
export async function hasAdapter() {
  if (!navigator.gpu) return false;
  try { return (await navigator.gpu.requestAdapter()) !== null; } catch (e) { return false; }
}
export async function importModule(url) { const m = await import(url); await m.default(); return m; }
"#)]
extern "C" {
    #[wasm_bindgen(js_name = hasAdapter)]
    async fn has_adapter() -> JsValue;
    #[wasm_bindgen(catch, js_name = importModule)]
    async fn import_module(url: &str) -> Result<JsValue, JsValue>;
    /// The WebGPU module's exports (webgpu/src/exports.rs).
    #[derive(Clone)]
    type Module;
    #[wasm_bindgen(method, catch)]
    async fn load_model(this: &Module, bytes: &[u8]) -> Result<JsValue, JsValue>;
    #[wasm_bindgen(method, catch)]
    async fn risk(this: &Module, clip: &str) -> Result<JsValue, JsValue>;
}

thread_local! {
    /// The WebGPU module once imported and its model loaded.
    static MODULE: RefCell<Option<Module>> = const { RefCell::new(None) };
}

/// Whether `navigator.gpu.requestAdapter()` gives an adapter (false without WebGPU or on error).
pub async fn adapter_available() -> bool {
    has_adapter().await.as_bool().unwrap_or(false)
}

fn message(e: &JsValue) -> String {
    e.dyn_ref::<js_sys::Error>()
        .map(|e| String::from(e.message()))
        .or_else(|| e.as_string())
        .unwrap_or_else(|| format!("{e:?}"))
}

async fn module() -> Result<Module, String> {
    if let Some(m) = MODULE.with(|m| m.borrow().clone()) {
        return Ok(m);
    }
    let m: Module = import_module(MODULE_URL)
        .await
        .map_err(|e| format!("cannot load the WebGPU module {MODULE_URL}: {}", message(&e)))?
        .unchecked_into();
    let bytes = crate::api::bytes(DEFAULT_MODEL_URL).await.map_err(|e| e.to_string())?;
    m.load_model(&bytes).await.map_err(|e| message(&e))?;
    MODULE.with(|cell| *cell.borrow_mut() = Some(m.clone()));
    Ok(m)
}

/// The risk of `clip` on WebGPU and the milliseconds inference took (module loading excluded).
pub async fn run(clip: &Clip) -> Result<(f32, f64), String> {
    let m = module().await?;
    let json = serde_json::to_string(clip).map_err(|e| e.to_string())?;
    let t0 = infer::now_ms();
    let risk = m.risk(&json).await.map_err(|e| message(&e))?;
    let ms = infer::now_ms() - t0;
    let risk = risk.as_f64().ok_or("the WebGPU module returned no number")?;
    Ok((risk as f32, ms))
}

/// The "Run on WebGPU" button with the backend, risk and time of the last WebGPU run.
#[component]
pub fn WebGpuPanel(clip: Signal<Option<Arc<Clip>>>) -> impl IntoView {
    let ready = RwSignal::new(false);
    let busy = RwSignal::new(false);
    let result = RwSignal::new(None::<(f32, f64)>);
    let status = RwSignal::new("Checking for a WebGPU adapter…".to_owned());
    spawn_local(async move {
        if adapter_available().await {
            ready.set(true);
            status.set("WebGPU adapter found: press the button to run the model there.".into());
        } else {
            status.set(format!(
                "No WebGPU adapter in this browser: the model runs on {}.",
                infer::BACKEND
            ));
        }
    });
    Effect::new(move |_| {
        clip.track();
        result.set(None);
    });
    let go = move |_| {
        let Some(c) = clip.get_untracked() else { return };
        busy.set(true);
        status.set("Running on WebGPU (the first run loads the module and compiles shaders)…".into());
        spawn_local(async move {
            match run(&c).await {
                Ok(r) => {
                    result.set(Some(r));
                    status.set(String::new());
                }
                Err(e) => status.set(format!("WebGPU failed, staying on CPU: {e}")),
            }
            busy.set(false);
        });
    };
    view! {
        <section class="webgpu" aria-label="WebGPU">
            <button on:click=go disabled=move || !ready.get() || busy.get()>"Run on WebGPU"</button>
            <span class="message" role="status" data-testid="webgpu-status">{move || status.get()}</span>
            {move || result.get().map(|(risk, ms)| view! {
                <dl class="stats">
                    <dt>"Backend"</dt><dd data-testid="webgpu-backend">{BACKEND}</dd>
                    <dt>"Model risk"</dt><dd data-testid="webgpu-risk" data-risk=risk.to_string()>{crate::widgets::risk_text(risk)}</dd>
                    <dt>"Inference time"</dt><dd data-testid="webgpu-ms">{format!("{ms:.1} ms")}</dd>
                </dl>
            })}
        </section>
    }
}
