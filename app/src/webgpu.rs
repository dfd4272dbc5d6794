//! WebGPU on demand: the adapter check, the second (WebGPU) wasm module fetched only when the user
//! asks for it, and a panel that runs the model there. Any failure leaves the page on CPU.

use std::cell::RefCell;
use std::sync::Arc;

use leptos::prelude::*;
use leptos::task::spawn_local;
use scenerisk_core::Clip;
use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::*;

use crate::infer::{self, DEFAULT_MODEL_URL, Prediction};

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
    async fn predict(this: &Module, clip: &str) -> Result<JsValue, JsValue>;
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

/// The risk and attention of `clip` on WebGPU and the milliseconds inference took (module loading
/// excluded).
pub async fn run(clip: &Clip) -> Result<(Prediction, f64), String> {
    let m = module().await?;
    let json = serde_json::to_string(clip).map_err(|e| e.to_string())?;
    let t0 = infer::now_ms();
    let answer = m.predict(&json).await.map_err(|e| message(&e))?;
    let ms = infer::now_ms() - t0;
    let text = answer.as_string().ok_or("the WebGPU module returned no text")?;
    let reveal = serde_json::from_str(&text).map_err(|e| format!("bad answer from the WebGPU module: {e}"))?;
    Ok((reveal, ms))
}

/// The largest differences between two explanations of one clip: (α of kept nodes, β), and
/// whether pooling kept the same nodes in every frame.
pub fn largest_differences(a: &Prediction, b: &Prediction) -> (f32, f32, bool) {
    let mut alpha = 0.0_f32;
    let mut beta = 0.0_f32;
    let mut same_kept = a.frames.len() == b.frames.len();
    for (fa, fb) in a.frames.iter().zip(&b.frames) {
        beta = beta.max((fa.beta - fb.beta).abs());
        same_kept &= fa.kept == fb.kept;
        for id in &fa.kept {
            if let (Some(x), Some(y)) = (fa.alpha.get(id), fb.alpha.get(id)) {
                alpha = alpha.max((x - y).abs());
            }
        }
    }
    (alpha, beta, same_kept)
}

/// A WebGPU run with the CPU's explanation of the same clip to compare it with.
struct Compared {
    risk: f32,
    ms: f64,
    differences: (f32, f32, bool),
}

/// The "Run on WebGPU" button with the backend, risk and time of the last WebGPU run; `on_run`
/// gets each run's explanation and milliseconds (so the page can show WebGPU's attention), and the
/// panel says how far that attention differs from the CPU's.
#[component]
pub fn WebGpuPanel(clip: Signal<Option<Arc<Clip>>>, on_run: Callback<(Arc<Prediction>, f64)>) -> impl IntoView {
    let ready = RwSignal::new(false);
    let busy = RwSignal::new(false);
    let result = RwSignal::new(None::<Arc<Compared>>);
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
            let compared = async {
                let cpu = infer::engine().await?.predict(&c)?;
                let (gpu, ms) = run(&c).await?;
                let differences = largest_differences(&gpu, &cpu);
                let risk = gpu.risk_f32();
                on_run.run((Arc::new(gpu), ms));
                Ok::<_, String>(Compared { risk, ms, differences })
            };
            match compared.await {
                Ok(r) => {
                    result.set(Some(Arc::new(r)));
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
            {move || result.get().map(|r| {
                let (alpha, beta, same_kept) = r.differences;
                view! {
                    <dl class="stats">
                        <dt>"Backend"</dt><dd data-testid="webgpu-backend">{BACKEND}</dd>
                        <dt>"Model risk"</dt><dd data-testid="webgpu-risk" data-risk=r.risk.to_string()>{crate::widgets::risk_text(r.risk)}</dd>
                        <dt>"Inference time"</dt><dd data-testid="webgpu-ms">{format!("{:.1} ms", r.ms)}</dd>
                        <dt>"Attention on screen"</dt>
                        <dd data-testid="webgpu-attention" data-alpha-diff=alpha.to_string() data-beta-diff=beta.to_string() data-same-kept=same_kept.to_string()>
                            {format!(
                                "from WebGPU; largest difference from the CPU: α {alpha:.1e}, β {beta:.1e}, {}",
                                if same_kept { "same nodes kept" } else { "pooling kept other nodes" }
                            )}
                        </dd>
                    </dl>
                }
            })}
        </section>
    }
}
