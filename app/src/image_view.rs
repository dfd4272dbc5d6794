//! The frame's camera image beside the bird's-eye view, each detected vehicle's box outlined in
//! the same colours as the BEV (class colours blind, pale grey → red by α·β after the reveal,
//! dark grey when pooled out). Boxes come from the clip (`frames[i].image.boxes`).

use std::sync::Arc;

use leptos::prelude::*;
use scenerisk_core::Clip;
use wasm_bindgen::JsCast;
use wasm_bindgen::closure::Closure;
use web_sys::{CanvasRenderingContext2d, HtmlCanvasElement, HtmlImageElement};

use crate::draw::{self, Scale, Shading};
use crate::infer::Prediction;

/// Box outline width in image pixels.
pub const BOX_LINE_PX: f64 = 3.0;

/// Sizes `canvas` to the loaded `image`, draws it and returns the 2-D context for overlays.
pub fn paint(canvas: &HtmlCanvasElement, image: &HtmlImageElement) -> Option<CanvasRenderingContext2d> {
    canvas.set_width(image.natural_width());
    canvas.set_height(image.natural_height());
    let ctx: CanvasRenderingContext2d = canvas.get_context("2d").ok()??.unchecked_into();
    let _ = ctx.draw_image_with_html_image_element(image, 0.0, 0.0);
    Some(ctx)
}

/// Starts loading `src` into a new image element; `on_load` / `on_error` run when it settles.
pub fn load(src: &str, on_load: impl FnMut() + 'static, on_error: impl FnMut() + 'static) -> Option<HtmlImageElement> {
    let img = HtmlImageElement::new().ok()?;
    let on_load = Closure::<dyn FnMut()>::new(on_load);
    let on_error = Closure::<dyn FnMut()>::new(on_error);
    img.set_onload(Some(on_load.as_ref().unchecked_ref()));
    img.set_onerror(Some(on_error.as_ref().unchecked_ref()));
    // The element owns the handlers for the page's lifetime (one pair per image loaded).
    on_load.forget();
    on_error.forget();
    img.set_src(src);
    Some(img)
}

/// Draws `image` (loaded) and the boxes of frame `frame` on `canvas`, sized to the image, in the
/// bird's-eye view's colours (`shading` as there).
pub fn draw_boxes(
    canvas: &HtmlCanvasElement,
    image: &HtmlImageElement,
    clip: &Clip,
    frame: usize,
    reveal: Option<&Prediction>,
    shading: Shading,
) {
    let Some(f) = clip.frames.get(frame) else { return };
    let Some(img) = &f.image else { return };
    let Some(ctx) = paint(canvas, image) else { return };
    let scale = reveal.and_then(|r| Scale::new(r, clip, shading));
    ctx.set_line_width(BOX_LINE_PX);
    ctx.set_font("bold 12px sans-serif");
    for (id, &[x, y, w, h]) in &img.boxes {
        let Some(o) = f.object(id) else { continue };
        let colour = draw::fill(clip, frame, o, scale.as_ref());
        ctx.set_stroke_style_str(&colour);
        ctx.stroke_rect(x, y, w, h);
        ctx.set_fill_style_str(&colour);
        let _ = ctx.fill_text(id, x, (y - 4.0).max(12.0));
    }
}

/// The image panel of the player; renders nothing for frames without an image.
#[component]
pub fn ImageView(
    clip: Signal<Option<Arc<Clip>>>,
    frame: RwSignal<usize>,
    reveal: Signal<Option<Arc<Prediction>>>,
    #[prop(optional)] shading: Shading,
) -> impl IntoView {
    let canvas = NodeRef::<leptos::html::Canvas>::new();
    let loaded = RwSignal::new(0_u32);
    let failed = RwSignal::new(None::<String>);
    let cache = StoredValue::new_local(std::collections::BTreeMap::<String, HtmlImageElement>::new());
    let url = move || {
        clip.with(|c| {
            c.as_ref()?
                .frames
                .get(frame.get())?
                .image
                .as_ref()
                .map(|i| i.url.clone())
        })
    };
    // The loaded image of `src`; starts loading it (once) and returns `None` until it is ready.
    let image = move |src: &str| -> Option<HtmlImageElement> {
        if let Some(img) = cache.with_value(|c| c.get(src).cloned()) {
            return (img.complete() && img.natural_width() > 0).then_some(img);
        }
        let owned = src.to_owned();
        let img = load(
            src,
            move || loaded.update(|n| *n += 1),
            move || failed.set(Some(owned.clone())),
        )?;
        cache.update_value(|c| {
            c.insert(src.to_owned(), img);
        });
        None
    };
    Effect::new(move |_| {
        loaded.track();
        let (Some(src), Some(el)) = (url(), canvas.get()) else {
            return;
        };
        let r = reveal.get();
        if failed.with_untracked(|f| f.as_deref() != Some(src.as_str())) {
            failed.set(None);
        }
        if let (Some(img), Some(c)) = (image(&src), clip.get()) {
            draw_boxes(&el, &img, &c, frame.get(), r.as_deref(), shading);
        }
    });
    let label = move || {
        format!(
            "Camera image of frame {} with the detected vehicles' boxes",
            frame.get() + 1
        )
    };
    view! {
        <Show when=move || url().is_some()>
            <figure class="camera">
                <canvas node_ref=canvas role="img" aria-label=label data-testid="camera"></canvas>
                <figcaption class="error">{move || failed.get().map(|u| format!("Cannot load the frame image {u}"))}</figcaption>
            </figure>
        </Show>
    }
}
