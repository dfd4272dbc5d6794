//! Browser tests of the app's parts in headless Chromium: the inference facade, what-if edits,
//! the canvas drawing and the player component (the outbox has `outbox.rs`).
//!
//! Run: `CHROMEDRIVER=/usr/bin/chromedriver WASM_BINDGEN_TEST_TIMEOUT=180
//! CARGO_TARGET_WASM32_UNKNOWN_UNKNOWN_RUNNER=wasm-bindgen-test-runner cargo test --release -p
//! scenerisk-app --target wasm32-unknown-unknown`.

#![cfg(target_arch = "wasm32")]

use std::sync::Arc;

use leptos::prelude::*;
use scenerisk_app::draw::{Scale, Shading};
use scenerisk_app::infer::{Engine, Prediction, explains_question};
use scenerisk_app::{demo, draw, join, player, select, widgets};
use scenerisk_core::Clip;
use wasm_bindgen::JsCast;
use wasm_bindgen_test::{console_log, wasm_bindgen_test, wasm_bindgen_test_configure};

wasm_bindgen_test_configure!(run_in_browser);

const MODEL: &[u8] = include_bytes!("../../public/models/default.srm");
const SAMPLES: &str = include_str!("../../public/clips/samples.jsonl");

fn samples() -> Vec<scenerisk_core::Clip> {
    let (clips, errors) = join::parse_lines("samples.jsonl", SAMPLES);
    assert!(errors.is_empty(), "{errors:?}");
    clips
}

#[wasm_bindgen_test]
fn the_bundled_model_explains_every_sample_clip() {
    let t0 = scenerisk_app::infer::now_ms();
    let engine = Engine::from_bytes(MODEL).expect("model loads");
    console_log!("model load: {:.1} ms", scenerisk_app::infer::now_ms() - t0);
    let mut highlighted = 0;
    for clip in samples() {
        let t0 = scenerisk_app::infer::now_ms();
        let r = engine.predict(&clip).expect("predicts");
        console_log!(
            "{}: risk {:.3} in {:.1} ms",
            clip.clip_id,
            r.risk,
            scenerisk_app::infer::now_ms() - t0
        );
        assert!((0.0..=1.0).contains(&r.risk));
        assert_eq!(r.frames.len(), clip.frames.len());
        let beta: f32 = r.frames.iter().map(|f| f.beta).sum();
        assert!((beta - 1.0).abs() < 1e-3, "β sums to {beta}");
        assert!(r.frames.iter().all(|f| f.alpha.contains_key(&clip.ego_id)));
        assert!(r.frames.iter().all(|f| !f.kept.is_empty()));
        let kept_a_vehicle = clip.frames.iter().zip(&r.frames).any(|(frame, att)| {
            frame
                .objects
                .iter()
                .any(|o| o.id != clip.ego_id && att.kept.contains(&o.id))
        });
        match r.top_vehicle(&clip) {
            Some(id) => {
                highlighted += 1;
                assert!(
                    r.frames.iter().any(|f| f.kept.contains(&id)),
                    "{id} was kept in a frame"
                );
                assert!(
                    explains_question(&r, &clip)
                        .unwrap()
                        .contains(&format!("vehicle ({id})"))
                );
            }
            None => {
                assert!(
                    !kept_a_vehicle,
                    "{}: a vehicle was kept, so one is highlighted",
                    clip.clip_id
                );
                assert!(
                    explains_question(&r, &clip)
                        .unwrap()
                        .contains("kept no other vehicle in any frame")
                );
            }
        }
        assert!(r.weight_max(&clip) > 0.0);
    }
    assert!(
        highlighted > 0,
        "the bundled model highlights a vehicle in some sample clip"
    );
}

#[wasm_bindgen_test]
fn a_server_prediction_line_parses_as_a_reveal() {
    let line = r#"{"clip_id":"c","risk":0.8,"label":1,"frames":[{"frame":0,"beta":1.0,"alpha":{"ego":0.5,"v1":0.9},"kept":["v1"]}]}"#;
    let r: Prediction = serde_json::from_str(line).unwrap();
    assert_eq!(r.risk, 0.8);
    assert_eq!(r.frames[0].kept, vec!["v1".to_owned()]);
    assert_eq!(r.frames[0].alpha["v1"], 0.9);
}

#[wasm_bindgen_test]
fn dragging_a_vehicle_moves_it_and_the_model_rescores() {
    let engine = Engine::from_bytes(MODEL).unwrap();
    let mut clip = samples().remove(0);
    let ego = clip.frames[0].object(&clip.ego_id).unwrap().clone();
    let id = clip.frames[0]
        .objects
        .iter()
        .find(|o| o.id != clip.ego_id)
        .unwrap()
        .id
        .clone();
    let before = engine.predict(&clip).unwrap().risk;
    let later = clip.frames[5].object(&id).unwrap().clone();
    demo::move_object(&mut clip, 0, &id, ego.x + 3.0, ego.y, false);
    let moved = clip.frames[0].object(&id).unwrap();
    assert_eq!((moved.x, moved.y), (ego.x + 3.0, ego.y));
    assert_eq!(clip.frames[5].object(&id).unwrap(), &later, "other frames untouched");
    demo::move_object(&mut clip, 0, &id, ego.x + 4.0, ego.y, true);
    assert!(
        (clip.frames[5].object(&id).unwrap().x - (later.x + 1.0)).abs() < 1e-9,
        "whole trajectory shifted"
    );
    let after = engine.predict(&clip).unwrap().risk;
    console_log!("what-if: risk {before:.3} -> {after:.3}");
    assert!(after.is_finite());
}

#[wasm_bindgen_test]
fn keys_and_colours() {
    let keys: Vec<_> = ["1", "2", "3", "4", "5", "6", "0"].map(widgets::value_of_key).into();
    assert_eq!(keys, [Some(-2), Some(-1), Some(0), Some(1), Some(2), None, None]);
    assert_eq!(draw::attention_colour(0.0), "rgb(215, 215, 215)");
    assert_eq!(draw::attention_colour(0.5), "rgb(253, 141, 60)");
    assert_eq!(draw::attention_colour(1.0), "rgb(189, 0, 38)");
    assert_eq!(draw::frame_colour(0.0), "rgb(255, 255, 255)");
    assert_eq!(widgets::rating_text(1), "+1 risky");
    assert_eq!(widgets::rating_text(0), "0 neutral");
}

/// `rgb(r, g, b)` or `#rrggbb` as numbers.
fn rgb_of(colour: &str) -> [f64; 3] {
    let v: Vec<f64> = match colour.strip_prefix('#') {
        Some(hex) => (0..3)
            .map(|i| f64::from(u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).unwrap()))
            .collect(),
        None => colour[4..colour.len() - 1]
            .split(',')
            .map(|c| c.trim().parse().unwrap())
            .collect(),
    };
    [v[0], v[1], v[2]]
}

#[wasm_bindgen_test]
fn the_reveal_colours_the_asked_vehicle_reddest_where_it_matters_and_the_ego_apart() {
    let clip = samples().into_iter().find(|c| c.clip_id == "sim7-00001").unwrap();
    let r = Engine::from_bytes(MODEL).unwrap().predict(&clip).unwrap();
    let top = r.top_vehicle(&clip).expect("a vehicle is asked about");
    // The frame where the asked vehicle weighs most: it leads that frame and tops the colour scale.
    let best = (0..clip.frames.len())
        .max_by(|&a, &b| {
            r.weight(a, &top)
                .unwrap_or(0.0)
                .total_cmp(&r.weight(b, &top).unwrap_or(0.0))
        })
        .unwrap();
    assert_eq!(
        r.ranked(&clip, best)[0].0,
        top,
        "frame {best}: {:?}",
        r.ranked(&clip, best)
    );
    let o = clip.frames[best].object(&top).unwrap();
    assert_eq!(per_frame(&clip, best, o, Some(&r)), draw::attention_colour(1.0));
    // A frame the model gives no weight (β = 0; here the frame it weighs least, set to 0) shows
    // its vehicles at the ramp's pale end, whatever their α: nothing there is highlighted.
    let ignored = (0..clip.frames.len())
        .min_by(|&a, &b| r.frames[a].beta.total_cmp(&r.frames[b].beta))
        .unwrap();
    assert_ne!(ignored, best, "the frame weighed least is not the one weighed most");
    let mut quiet = r.clone();
    quiet.frames[ignored].beta = 0.0;
    for v in clip.frames[ignored].objects.iter().filter(|v| v.id != clip.ego_id) {
        let c = rgb_of(&per_frame(&clip, ignored, v, Some(&quiet)));
        let low = rgb_of(&draw::attention_colour(0.0));
        assert!(c.iter().zip(low).all(|(a, b)| (a - b).abs() <= 3.0), "{}: {c:?}", v.id);
    }
    // The ego is the same colour blind and revealed, and far from every ramp colour.
    let ego = clip.frames[best].object(&clip.ego_id).unwrap();
    assert_eq!(per_frame(&clip, best, ego, None), draw::EGO);
    assert_eq!(per_frame(&clip, best, ego, Some(&r)), draw::EGO);
    let e = rgb_of(draw::EGO);
    for t in 0..=20 {
        let c = rgb_of(&draw::attention_colour(f64::from(t) / 20.0));
        let d: f64 = c.iter().zip(e).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
        assert!(d > 100.0, "ego colour {e:?} close to the ramp at {t}/20: {c:?}");
    }
    // The asked vehicle is ringed on the canvas.
    let canvas: web_sys::HtmlCanvasElement = document().create_element("canvas").unwrap().unchecked_into();
    let view = draw::View::WIDE;
    draw::draw(&canvas, &view, &clip, best, Some(&r), Shading::PerFrame);
    let (px, py) = view.to_px(&clip, best, o.x, o.y);
    let half = (o.width * view.px_per_m + 8.0) / 2.0;
    let (rx, ry) = (px - half * o.heading.sin(), py - half * o.heading.cos());
    assert_eq!(
        &pixel(&canvas, rx.floor(), (ry - 0.5).round())[..3],
        &[0x00, 0xb4, 0xd8],
        "the asked vehicle is ringed"
    );
    assert!(
        explains_question(&r, &clip)
            .unwrap()
            .contains(&format!("ringed vehicle ({top})"))
    );
    // The readout's numbers for that frame.
    let (id, alpha, weight) = r.ranked(&clip, best)[0].clone();
    assert_eq!(
        (id.as_str(), alpha, weight),
        (
            top.as_str(),
            r.frames[best].alpha[&top],
            r.frames[best].alpha[&top] * r.frames[best].beta
        )
    );
}

#[wasm_bindgen_test]
fn a_risk_only_prediction_has_no_attention_to_ask_about() {
    let clip = samples().remove(0);
    let r: Prediction = serde_json::from_str(r#"{"risk": 0.42}"#).unwrap();
    assert!(!r.has_attention());
    assert_eq!(explains_question(&r, &clip), None);
    let car = clip.frames[0].objects.iter().find(|o| o.id != clip.ego_id).unwrap();
    assert_eq!(
        per_frame(&clip, 0, car, Some(&r)),
        per_frame(&clip, 0, car, None),
        "class colours stay"
    );
}

#[wasm_bindgen_test]
fn a_narrow_view_turns_the_road_up_the_screen_and_shows_the_same_span() {
    let clip = samples().remove(0);
    assert_eq!(draw::View::fit(&clip, 800.0, 900.0), draw::View::WIDE);
    assert_eq!(draw::View::fit(&clip, 0.0, 900.0), draw::View::WIDE);
    let phone = draw::View::fit(&clip, 358.0, 844.0);
    assert!(phone.portrait, "{phone:?}");
    assert!(
        (phone.half_span_m() - draw::HALF_SPAN_M).abs() < 1e-9,
        "±40 m as on a desktop: {phone:?}"
    );
    let (w, h) = phone.size_px(&clip);
    assert!(w <= 358.0 && h <= draw::MAX_PORTRAIT_PX, "fits the phone: {w} × {h}");
    let ego = clip.frames[3].object(&clip.ego_id).unwrap();
    let (ex, ey) = phone.to_px(&clip, 3, ego.x, ego.y);
    assert!((ey - h / 2.0).abs() < 1e-9, "the ego is centred along the road");
    let (_, ahead) = phone.to_px(&clip, 3, ego.x + 10.0, ego.y);
    assert!(ahead < ey, "ahead is up");
    let (left, _) = phone.to_px(&clip, 3, ego.x, ego.y + 3.0);
    assert!(left < ex, "the lanes to the left are on the left");
    let (x, y) = phone.from_px(&clip, 3, 40.0, 70.0);
    let (px, py) = phone.to_px(&clip, 3, x, y);
    assert!((px - 40.0).abs() < 1e-9 && (py - 70.0).abs() < 1e-9);
    for f in 0..clip.frames.len() {
        assert_eq!(
            select::selectable(&phone, &clip, f),
            select::selectable(&draw::View::WIDE, &clip, f),
            "frame {f}: the phone shows the desktop's vehicles"
        );
    }
}

#[wasm_bindgen_test]
fn a_portrait_canvas_says_what_it_shows_and_draws_the_ego_where_it_is() {
    let clip = samples().remove(0);
    let canvas: web_sys::HtmlCanvasElement = document().create_element("canvas").unwrap().unchecked_into();
    let phone = draw::View::fit(&clip, 358.0, 844.0);
    draw::draw(&canvas, &phone, &clip, 0, None, Shading::WholeClip);
    assert_eq!(canvas.get_attribute("data-view-ahead-m").as_deref(), Some("40.0"));
    assert_eq!(canvas.get_attribute("data-view-behind-m").as_deref(), Some("40.0"));
    let ego = clip.frames[0].object(&clip.ego_id).unwrap();
    let within: Vec<&str> = clip.frames[0]
        .objects
        .iter()
        .filter(|o| (o.x - ego.x).abs() <= 40.0)
        .map(|o| o.id.as_str())
        .collect();
    assert_eq!(canvas.get_attribute("data-drawn").unwrap(), within.join(","));
    let ratio = web_sys::window().unwrap().device_pixel_ratio().max(1.0);
    let (px, py) = phone.to_px(&clip, 0, ego.x - ego.length / 4.0, ego.y + ego.width / 4.0);
    assert_eq!(
        &pixel(&canvas, (px * ratio).floor(), (py * ratio).floor())[..3],
        &[0x5e, 0x3c, 0x99]
    );
}

#[wasm_bindgen_test]
fn a_ringed_vehicle_beyond_the_view_gets_a_marker_at_that_end() {
    let clip = samples().remove(0);
    let ego = clip.frames[0].object(&clip.ego_id).unwrap();
    let far = clip.frames[0]
        .objects
        .iter()
        .find(|o| o.x - ego.x > 45.0)
        .expect("a vehicle more than 45 m ahead in the sample");
    // Attention on that vehicle alone, in every frame: it is the one ringed.
    let frames = (0..clip.frames.len())
        .map(|f| scenerisk_core::wire::FrameAttention {
            frame: f,
            beta: 1.0,
            alpha: [(far.id.clone(), 1.0)].into_iter().collect(),
            kept: vec![far.id.clone()],
        })
        .collect();
    let r = Prediction {
        risk: 0.5,
        frames,
        ..Prediction::default()
    };
    assert_eq!(r.top_vehicle(&clip).as_deref(), Some(far.id.as_str()));
    let canvas: web_sys::HtmlCanvasElement = document().create_element("canvas").unwrap().unchecked_into();
    let view = draw::View::WIDE;
    draw::draw(&canvas, &view, &clip, 0, Some(&r), Shading::WholeClip);
    let (_, py) = view.to_px(&clip, 0, ego.x, far.y);
    assert_eq!(
        &pixel(&canvas, view.along_px - 8.0, py.round())[..3],
        &[0x00, 0xb4, 0xd8],
        "the marker at the front end"
    );
}

#[wasm_bindgen_test]
fn the_whole_clip_shading_keeps_the_attended_vehicle_marked_in_every_frame() {
    let clip = samples().remove(0);
    let r = Engine::from_bytes(MODEL).unwrap().predict(&clip).unwrap();
    let top = r.top_vehicle(&clip).expect("a vehicle is asked about");
    let scale = Scale::new(&r, &clip, Shading::WholeClip).unwrap();
    for (f, frame) in clip.frames.iter().enumerate() {
        if frame.object(&top).is_some() {
            assert_eq!(scale.of(f, &top), Some(1.0), "frame {f}");
        }
    }
    // A frame the model gives no weight: per frame it shows nothing, the whole clip keeps the mark.
    let mut quiet = r.clone();
    let shown = (0..clip.frames.len())
        .find(|&f| quiet.weight(f, &top).is_some())
        .expect("the asked vehicle is kept in some frame");
    quiet.frames[shown].beta = 0.0;
    let per_frame = Scale::new(&quiet, &clip, Shading::PerFrame).unwrap();
    let whole = Scale::new(&quiet, &clip, Shading::WholeClip).unwrap();
    assert_eq!(per_frame.of(shown, &top), Some(0.0), "frame {shown}: pale per frame");
    assert_eq!(
        whole.of(shown, &top),
        Some(1.0),
        "frame {shown}: still marked over the clip"
    );
}

fn document() -> web_sys::Document {
    web_sys::window().unwrap().document().unwrap()
}

/// A vehicle's fill with the demo's per-frame shading.
fn per_frame(clip: &Clip, frame: usize, o: &scenerisk_core::Object, reveal: Option<&Prediction>) -> String {
    draw::fill(
        clip,
        frame,
        o,
        reveal.and_then(|r| Scale::new(r, clip, Shading::PerFrame)).as_ref(),
    )
}

fn pixel(canvas: &web_sys::HtmlCanvasElement, x: f64, y: f64) -> Vec<u8> {
    let ctx: web_sys::CanvasRenderingContext2d = canvas.get_context("2d").unwrap().unwrap().unchecked_into();
    ctx.get_image_data(x, y, 1.0, 1.0).unwrap().data().to_vec()
}

#[wasm_bindgen_test]
fn the_canvas_keeps_the_ego_purple_and_colours_vehicles_by_attention_after_the_reveal() {
    let clip = samples().remove(0);
    let canvas: web_sys::HtmlCanvasElement = document().create_element("canvas").unwrap().unchecked_into();
    let view = draw::View::WIDE;
    draw::draw(&canvas, &view, &clip, 0, None, Shading::PerFrame);
    let ego = clip.frames[0].object(&clip.ego_id).unwrap();
    let (px, py) = view.to_px(&clip, 0, ego.x - ego.length / 4.0, ego.y + ego.width / 4.0);
    assert_eq!(canvas.width(), 800);
    assert_eq!(&pixel(&canvas, px, py)[..3], &[0x5e, 0x3c, 0x99]);
    let other = clip.frames[0]
        .objects
        .iter()
        .find(|o| o.id != clip.ego_id && (o.x - ego.x).abs() < 35.0)
        .unwrap();
    let (ox, oy) = view.to_px(&clip, 0, other.x - other.length / 4.0, other.y + other.width / 4.0);
    assert_eq!(&pixel(&canvas, ox, oy)[..3], &[0x1f, 0x77, 0xb4], "class colour blind");
    let engine = Engine::from_bytes(MODEL).unwrap();
    let r = engine.predict(&clip).unwrap();
    draw::draw(&canvas, &view, &clip, 0, Some(&r), Shading::PerFrame);
    assert_eq!(
        &pixel(&canvas, px, py)[..3],
        &[0x5e, 0x3c, 0x99],
        "the ego keeps its colour"
    );
    let want = rgb_of(&per_frame(&clip, 0, other, Some(&r)));
    let got = pixel(&canvas, ox, oy);
    assert_eq!(
        [f64::from(got[0]), f64::from(got[1]), f64::from(got[2])],
        want,
        "attention replaces the class colour"
    );
    let (cx, cy) = view.to_px(&clip, 0, other.x, other.y);
    assert_eq!(view.hit(&clip, 0, cx, cy), Some(other.id.clone()));
    assert_eq!(view.hit(&clip, 0, px, py), None, "the ego is not draggable");
}

#[wasm_bindgen_test]
async fn the_player_renders_labelled_controls_and_steps() {
    let clip = Arc::new(samples().remove(1));
    let frame = RwSignal::new(0_usize);
    let host: web_sys::HtmlElement = document().create_element("div").unwrap().unchecked_into();
    document().body().unwrap().append_child(&host).unwrap();
    let c = clip.clone();
    leptos::mount::mount_to(host.clone(), move || {
        view! { <player::Player clip=Signal::derive(move || Some(c.clone())) frame=frame keys=true /> }
    })
    .forget();
    scenerisk_app::sleep(50).await;
    let canvas = host.query_selector("canvas").unwrap().expect("a canvas");
    assert!(
        canvas
            .get_attribute("aria-label")
            .unwrap()
            .starts_with("Bird's-eye view")
    );
    let buttons = host.query_selector_all("button").unwrap();
    assert!(buttons.length() >= 3);
    for i in 0..buttons.length() {
        let b: web_sys::Element = buttons.get(i).unwrap().unchecked_into();
        assert!(b.get_attribute("aria-label").is_some_and(|l| !l.is_empty()));
    }
    let event = web_sys::KeyboardEvent::new_with_keyboard_event_init_dict("keydown", &{
        let init = web_sys::KeyboardEventInit::new();
        init.set_key("ArrowRight");
        init
    })
    .unwrap();
    frame.set(3);
    web_sys::window().unwrap().dispatch_event(&event).unwrap();
    assert_eq!(frame.get_untracked(), 4, "→ pauses and steps one frame");
    host.remove();
}

fn key(target: &web_sys::EventTarget, key: &str, shift: bool) {
    let init = web_sys::KeyboardEventInit::new();
    init.set_key(key);
    init.set_shift_key(shift);
    init.set_bubbles(true);
    init.set_cancelable(true);
    let event = web_sys::KeyboardEvent::new_with_keyboard_event_init_dict("keydown", &init).unwrap();
    target.dispatch_event(&event).unwrap();
}

#[wasm_bindgen_test]
async fn the_keyboard_selects_a_vehicle_moves_it_and_rescores() {
    let engine = Engine::from_bytes(MODEL).unwrap();
    let start = samples().remove(0);
    let clip = RwSignal::new(Some(Arc::new(start.clone())));
    let frame = RwSignal::new(0_usize);
    let risks = RwSignal::new(Vec::<f32>::new());
    let on_drag = Callback::new(move |d: player::Drag| {
        let mut edited = (*clip.get_untracked().unwrap()).clone();
        demo::move_object(&mut edited, 0, &d.id, d.x, d.y, false);
        let risk = engine.predict(&edited).unwrap().risk_f32();
        risks.update(|r| r.push(risk));
        clip.set(Some(Arc::new(edited)));
    });
    let host: web_sys::HtmlElement = document().create_element("div").unwrap().unchecked_into();
    host.style().set_property("width", "800px").unwrap();
    document().body().unwrap().append_child(&host).unwrap();
    leptos::mount::mount_to(host.clone(), move || {
        view! { <player::Player clip=clip.into() frame=frame keys=true on_drag=on_drag /> }
    })
    .forget();
    scenerisk_app::sleep(50).await;
    let canvas: web_sys::HtmlCanvasElement = host.query_selector("canvas").unwrap().unwrap().unchecked_into();
    assert_eq!(canvas.get_attribute("tabindex").as_deref(), Some("0"), "focusable");
    assert_eq!(
        canvas.get_attribute("role").as_deref(),
        Some("application"),
        "keys go to the view"
    );
    assert!(canvas.get_attribute("aria-label").unwrap().contains("press n"));
    let status = || {
        host.query_selector("[data-testid=selection]")
            .unwrap()
            .unwrap()
            .text_content()
            .unwrap()
    };
    assert!(status().starts_with("No vehicle selected"), "{}", status());
    frame.set(0);
    let ids = select::selectable(&draw::View::WIDE, &start, 0);
    assert!(ids.len() >= 2 && !ids.contains(&start.ego_id), "{ids:?}");
    key(&canvas, "n", false);
    key(&canvas, "n", false);
    key(&canvas, "n", true);
    let id = ids[0].clone();
    scenerisk_app::sleep(20).await;
    assert!(status().starts_with(&format!("Selected {id}:")), "{}", status());
    let o = start.frames[0].object(&id).unwrap();
    let (px, py) = draw::View::WIDE.to_px(&start, 0, o.x, o.y);
    let half = (o.width * draw::View::WIDE.px_per_m + 8.0) / 2.0;
    let (rx, ry) = (px - half * o.heading.sin(), py - half * o.heading.cos());
    let ring = pixel(&canvas, rx.floor(), (ry - 0.5).round());
    assert_eq!(&ring[..3], &[0xff, 0x98, 0x00], "selection ring drawn");
    for k in [
        "ArrowUp",
        "ArrowUp",
        "ArrowRight",
        "ArrowLeft",
        "ArrowLeft",
        "ArrowDown",
    ] {
        key(&canvas, k, false);
    }
    let moved = clip.get_untracked().unwrap();
    let m = moved.frames[0].object(&id).unwrap();
    assert_eq!(
        ((m.x - o.x) / select::STEP_M, (m.y - o.y) / select::STEP_M),
        (-1.0, 1.0)
    );
    assert_eq!(frame.get_untracked(), 0, "arrows move the vehicle, not the frame");
    assert_eq!(moved.frames[1], start.frames[1], "other frames untouched");
    assert_eq!(risks.get_untracked().len(), 6, "one re-score per key press");
    key(&canvas, "Escape", false);
    key(&canvas, "ArrowRight", false);
    assert_eq!(risks.get_untracked().len(), 6, "nothing selected: arrows do not move");
    host.remove();
}

#[wasm_bindgen_test]
fn loading_a_file_twice_replaces_clips_and_lists_every_rejected_line() {
    let mut listed: Vec<Arc<scenerisk_core::Clip>> = samples().into_iter().map(Arc::new).collect();
    let n = listed.len();
    let mut own = samples().remove(0);
    own.clip_id = "own-1".into();
    let line = serde_json::to_string(&own).unwrap();
    let text = format!("{line}\n{}\n{{\"clip_id\": 3}}\n", &SAMPLES[..120]);
    let (new, errors) = join::parse_lines("mine.jsonl", &text);
    let (added, replaced) = demo::merge_clips(&mut listed, new);
    assert_eq!(
        (added, replaced.len(), listed.len()),
        (vec!["own-1".to_owned()], 0, n + 1)
    );
    let report = demo::LoadReport::new("mine.jsonl", &["own-1".into()], &[], &errors);
    assert!(report.has_errors());
    assert!(report.rejected.len() >= 2, "{:?}", report.rejected);
    assert!(
        report.rejected[0].starts_with("mine.jsonl:2: "),
        "{:?}",
        report.rejected
    );
    assert!(
        report.rejected.iter().any(|e| e.starts_with("mine.jsonl:3")),
        "{:?}",
        report.rejected
    );
    let (added, replaced) = demo::merge_clips(&mut listed, samples());
    assert_eq!(
        (added.len(), replaced.len(), listed.len()),
        (0, n, n + 1),
        "no id listed twice"
    );
    let again = demo::LoadReport::new("samples.jsonl", &added, &replaced, &[]);
    assert!(!again.has_errors());
    assert!(
        again
            .summary
            .starts_with(&format!("samples.jsonl: replaced {n} listed clip(s)")),
        "{}",
        again.summary
    );
}

#[wasm_bindgen_test]
fn a_speed_edit_changes_one_frame_or_the_whole_trajectory_and_the_change_reads_in_points() {
    let start = samples().remove(0);
    let id = start.frames[0]
        .objects
        .iter()
        .find(|o| o.id != start.ego_id)
        .unwrap()
        .id
        .clone();
    let speed = |c: &scenerisk_core::Clip, f: usize| c.frames[f].object(&id).map(|o| o.speed);
    let mut one = start.clone();
    demo::set_speed(&mut one, 0, &id, 3.0, false);
    assert_eq!(speed(&one, 0), Some(3.0));
    assert_eq!(one.frames[1], start.frames[1], "other frames untouched");
    let mut whole = start.clone();
    demo::set_speed(&mut whole, 0, &id, 0.0, true);
    let shift = -speed(&start, 0).unwrap();
    for f in 0..start.frames.len() {
        if let (Some(a), Some(b)) = (speed(&start, f), speed(&whole, f)) {
            assert!((b - (a + shift).max(0.0)).abs() < 1e-9, "frame {f}: {a} -> {b}");
        }
    }
    let engine = Engine::from_bytes(MODEL).unwrap();
    let (before, after) = (
        engine.predict(&start).unwrap().risk,
        engine.predict(&whole).unwrap().risk,
    );
    console_log!("speed what-if: {before:.4} -> {after:.4}");
    assert_ne!(before, after, "the model reads speeds");
    assert_eq!(demo::risk_change(0.321, 0.3), "+2.1 points");
    assert_eq!(demo::risk_change(0.3, 0.3), "no change");
    assert_eq!(widgets::risk_text(0.3049), "30.5 % (rather safe)");
}
