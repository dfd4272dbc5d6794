//! Browser tests of frame images: the player's camera panel with attention-coloured boxes, and the
//! calibration page's maths path (core's homography through `calibrate::camera_toml`).

#![cfg(target_arch = "wasm32")]

use std::sync::Arc;

use leptos::prelude::*;
use scenerisk_app::draw::{Scale, Shading};
use scenerisk_app::infer::Engine;
use scenerisk_app::{calibrate, draw, join, player};
use scenerisk_core::FrameImage;
use scenerisk_core::image::Camera;
use wasm_bindgen::JsCast;
use wasm_bindgen_test::{wasm_bindgen_test, wasm_bindgen_test_configure};

wasm_bindgen_test_configure!(run_in_browser);

const MODEL: &[u8] = include_bytes!("../../public/models/default.srm");
const SAMPLES: &str = include_str!("../../public/clips/samples.jsonl");

fn document() -> web_sys::Document {
    web_sys::window().unwrap().document().unwrap()
}

fn canvas(w: u32, h: u32) -> web_sys::HtmlCanvasElement {
    let c: web_sys::HtmlCanvasElement = document().create_element("canvas").unwrap().unchecked_into();
    c.set_width(w);
    c.set_height(h);
    c
}

fn rgb(canvas: &web_sys::HtmlCanvasElement, x: f64, y: f64) -> String {
    let ctx: web_sys::CanvasRenderingContext2d = canvas.get_context("2d").unwrap().unwrap().unchecked_into();
    let d = ctx.get_image_data(x, y, 1.0, 1.0).unwrap().data().to_vec();
    format!("rgb({}, {}, {})", d[0], d[1], d[2])
}

/// `#rrggbb` as `rgb(r, g, b)`; `rgb(...)` unchanged.
fn as_rgb(colour: &str) -> String {
    match colour.strip_prefix('#') {
        Some(hex) => {
            let c = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).unwrap();
            format!("rgb({}, {}, {})", c(0), c(2), c(4))
        }
        None => colour.to_owned(),
    }
}

/// A plain grey 320 × 180 PNG as a `data:` URL.
fn grey_frame() -> String {
    let c = canvas(320, 180);
    let ctx: web_sys::CanvasRenderingContext2d = c.get_context("2d").unwrap().unwrap().unchecked_into();
    ctx.set_fill_style_str("#808080");
    ctx.fill_rect(0.0, 0.0, 320.0, 180.0);
    c.to_data_url().unwrap()
}

#[wasm_bindgen_test]
async fn the_player_shows_the_frame_image_with_boxes_coloured_like_the_bev() {
    let (mut clips, errors) = join::parse_lines("samples.jsonl", SAMPLES);
    assert!(errors.is_empty());
    let mut clip = clips.remove(0);
    let ids: Vec<String> = clip.frames[0]
        .objects
        .iter()
        .map(|o| o.id.clone())
        .filter(|id| *id != clip.ego_id)
        .take(2)
        .collect();
    let boxes = [
        (ids[0].clone(), [20.0, 40.0, 60.0, 50.0]),
        (ids[1].clone(), [200.0, 60.0, 80.0, 70.0]),
    ];
    clip.frames[0].image = Some(FrameImage {
        url: grey_frame(),
        boxes: boxes.iter().cloned().collect(),
    });
    assert!(scenerisk_core::validate::validate_clip(&clip).is_empty());
    let reveal = Arc::new(Engine::from_bytes(MODEL).unwrap().predict(&clip).unwrap());
    let clip = Arc::new(clip);
    let shown = RwSignal::new(None::<Arc<scenerisk_app::infer::Prediction>>);
    let frame = RwSignal::new(0_usize);
    let host: web_sys::HtmlElement = document().create_element("div").unwrap().unchecked_into();
    document().body().unwrap().append_child(&host).unwrap();
    let c = clip.clone();
    leptos::mount::mount_to(host.clone(), move || {
        view! { <player::Player clip=Signal::derive(move || Some(c.clone())) frame=frame reveal=shown /> }
    })
    .forget();
    scenerisk_app::sleep(20).await;
    let pause: web_sys::HtmlElement = host.query_selector("button").unwrap().unwrap().unchecked_into();
    assert!(pause.get_attribute("aria-label").unwrap().starts_with("Pause"));
    pause.click();
    frame.set(0);
    scenerisk_app::sleep(300).await;
    let camera: web_sys::HtmlCanvasElement = host
        .query_selector("[data-testid=camera]")
        .unwrap()
        .expect("a camera view")
        .unchecked_into();
    assert_eq!((camera.width(), camera.height()), (320, 180), "sized to the image");
    for (id, [x, y, w, _]) in &boxes {
        let o = clip.frames[0].object(id).unwrap();
        assert_eq!(
            rgb(&camera, x + w / 2.0, *y),
            as_rgb(&draw::fill(&clip, 0, o, None)),
            "{id}: class colour before the reveal"
        );
    }
    assert_eq!(rgb(&camera, 150.0, 20.0), "rgb(128, 128, 128)", "the image itself");
    shown.set(Some(reveal.clone()));
    frame.set(0);
    scenerisk_app::sleep(50).await;
    let scale = Scale::new(&reveal, &clip, Shading::PerFrame);
    for (id, [x, y, w, _]) in &boxes {
        let o = clip.frames[0].object(id).unwrap();
        let want = as_rgb(&draw::fill(&clip, 0, o, scale.as_ref()));
        let got = rgb(&camera, x + w / 2.0, *y);
        assert_eq!(got, want, "{id}: attention colour after the reveal");
    }
    frame.set(1);
    scenerisk_app::sleep(50).await;
    assert!(
        host.query_selector("[data-testid=camera]").unwrap().is_none(),
        "frame 1 has no image"
    );
    host.remove();
}

#[wasm_bindgen_test]
fn calibration_text_is_core_camera_toml_and_errors_are_named() {
    let rows = |cells: [[&str; 4]; 4]| cells.map(|r| r.map(str::to_owned));
    let good = rows([
        ["100", "400", "10", "2"],
        ["540", "400", "10", "-2"],
        ["380", "250", "30", "-2"],
        ["260", "250.5", "30", "2"],
    ]);
    let text = calibrate::camera_toml(&good).unwrap();
    let camera = Camera::from_points(
        [[100.0, 400.0], [540.0, 400.0], [380.0, 250.0], [260.0, 250.5]],
        [[10.0, 2.0], [10.0, -2.0], [30.0, -2.0], [30.0, 2.0]],
    )
    .unwrap();
    assert_eq!(text, camera.to_toml_string());
    assert_eq!(Camera::from_toml_str(&text).unwrap(), camera, "reads back");
    let mut bad = good.clone();
    bad[1][2] = "ten".into();
    assert_eq!(
        calibrate::camera_toml(&bad).unwrap_err(),
        "point 2, X forward (m): not a number: \"ten\""
    );
    let line = rows([
        ["0", "0", "0", "0"],
        ["1", "1", "1", "1"],
        ["2", "2", "2", "2"],
        ["3", "5", "3", "5"],
    ]);
    assert!(calibrate::camera_toml(&line).unwrap_err().contains("collinear"));
}
