//! `/calibrate`: load a frame, click four road points, type their ground positions (metres) and
//! get the homography camera TOML exactly as `scenerisk calibrate` writes it (core's `Camera`).

use leptos::prelude::*;
use scenerisk_core::image::Camera;
use web_sys::HtmlImageElement;

use crate::image_view;

/// Column names of one point row: image `u`, `v` (pixels), ground `X`, `Y` (metres).
pub const COLUMNS: [&str; 4] = ["u (px)", "v (px)", "X forward (m)", "Y left (m)"];

/// Parses the four rows `[u, v, X, Y]` and fits the camera; the TOML text or what is wrong.
pub fn camera_toml(rows: &[[String; 4]; 4]) -> Result<String, String> {
    let mut image = [[0.0; 2]; 4];
    let mut ground = [[0.0; 2]; 4];
    for (i, row) in rows.iter().enumerate() {
        for (j, text) in row.iter().enumerate() {
            let value: f64 = text
                .trim()
                .parse()
                .map_err(|_| format!("point {}, {}: not a number: {text:?}", i + 1, COLUMNS[j]))?;
            if j < 2 {
                image[i][j] = value;
            } else {
                ground[i][j - 2] = value;
            }
        }
    }
    let camera = Camera::from_points(image, ground).map_err(|e| e.to_string())?;
    Ok(camera.to_toml_string())
}

/// Draws `image` and the numbered image points on `canvas` (sized to the image).
fn draw(canvas: &web_sys::HtmlCanvasElement, image: &HtmlImageElement, points: &[(f64, f64)]) {
    let Some(ctx) = image_view::paint(canvas, image) else {
        return;
    };
    ctx.set_line_width(2.0);
    ctx.set_font("bold 14px sans-serif");
    for (i, &(u, v)) in points.iter().enumerate() {
        ctx.set_stroke_style_str("#ff9800");
        ctx.begin_path();
        let _ = ctx.arc(u, v, 6.0, 0.0, std::f64::consts::TAU);
        ctx.stroke();
        ctx.set_fill_style_str("#ff9800");
        let _ = ctx.fill_text(&(i + 1).to_string(), u + 8.0, v - 8.0);
    }
}

/// The calibration page.
#[component]
pub fn Calibrate() -> impl IntoView {
    let rows: [[RwSignal<String>; 4]; 4] =
        std::array::from_fn(|_| std::array::from_fn(|_| RwSignal::new(String::new())));
    let image = StoredValue::new_local(None::<HtmlImageElement>);
    let loaded = RwSignal::new(0_u32);
    let message = RwSignal::new(String::new());
    let toml = RwSignal::new(None::<String>);
    let canvas = NodeRef::<leptos::html::Canvas>::new();
    let file = NodeRef::<leptos::html::Input>::new();
    let points = move || -> Vec<(f64, f64)> {
        rows.iter()
            .map_while(|r| Some((r[0].get().trim().parse().ok()?, r[1].get().trim().parse().ok()?)))
            .collect()
    };
    Effect::new(move |_| {
        loaded.track();
        let p = points();
        if let (Some(el), Some(img)) = (canvas.get(), image.get_value()) {
            draw(&el, &img, &p);
        }
    });
    let load = move |_| {
        let Some(f) = file.get().and_then(|i| i.files()).and_then(|l| l.get(0)) else {
            return;
        };
        let Ok(url) = web_sys::Url::create_object_url_with_blob(&f) else {
            message.set("Cannot open the image.".into());
            return;
        };
        let on_load = move || {
            message.set("Click the four road points, in order, then type where they are on the road.".into());
            loaded.update(|n| *n += 1);
        };
        let on_error = move || message.set("That file is not an image this browser can show.".into());
        let Some(img) = image_view::load(&url, on_load, on_error) else {
            return;
        };
        image.set_value(Some(img));
    };
    let click = move |ev: web_sys::MouseEvent| {
        let Some(el) = canvas.get_untracked() else { return };
        let Some(row) = rows
            .iter()
            .find(|r| r[0].get_untracked().trim().is_empty() || r[1].get_untracked().trim().is_empty())
        else {
            message.set("Four points are set: edit them below or press Clear.".into());
            return;
        };
        let k = f64::from(el.width()) / f64::from(el.client_width().max(1));
        row[0].set(format!("{}", (f64::from(ev.offset_x()) * k * 10.0).round() / 10.0));
        row[1].set(format!("{}", (f64::from(ev.offset_y()) * k * 10.0).round() / 10.0));
    };
    let clear = move |_| {
        rows.iter()
            .for_each(|r| r[..2].iter().for_each(|c| c.set(String::new())));
        toml.set(None);
    };
    let compute = move |_| {
        let texts: [[String; 4]; 4] = rows.map(|r| r.map(|c| c.get_untracked()));
        match camera_toml(&texts) {
            Ok(t) => {
                toml.set(Some(t));
                message.set(String::new());
            }
            Err(e) => {
                toml.set(None);
                message.set(format!("Cannot fit the homography: {e}"));
            }
        }
    };
    let table = rows
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let cells = r
                .iter()
                .zip(COLUMNS)
                .map(|(&cell, name)| {
                    let aria = format!("Point {} {name}", i + 1);
                    view! { <td><input type="text" inputmode="decimal" size="8" bind:value=cell aria-label=aria /></td> }
                })
                .collect_view();
            view! { <tr><th scope="row">{i + 1}</th>{cells}</tr> }
        })
        .collect_view();
    let save = move |_| {
        if let Some(t) = toml.get_untracked()
            && let Err(e) = crate::save_text(&t, "cam.toml")
        {
            message.set(e);
        }
    };
    view! {
        <h1>"Camera calibration"</h1>
        <p>"Load a frame of your dash-cam video, click four points on the road (e.g. lane-marking corners) and type where each lies on the road: "
            <b>"X"</b>" metres forward and "<b>"Y"</b>" metres left of the camera's ground point. No three points on one line. The result is the "
            <code>"cam.toml"</code>" that "<code>"scenerisk calibrate"</code>" writes, for "<code>"scenerisk image-clip --camera"</code>"."</p>
        <label>"Frame image " <input type="file" accept="image/*" node_ref=file on:change=load aria-label="Load a frame image" /></label>
        <p class="message" role="status" data-testid="calibrate-message">{move || message.get()}</p>
        <canvas class="calibrate" node_ref=canvas on:click=click role="img" aria-label="The frame; click to place the next image point"></canvas>
        <table class="points">
            <thead><tr><th scope="col">"point"</th>{COLUMNS.map(|c| view! { <th scope="col">{c}</th> }).collect_view()}</tr></thead>
            <tbody>{table}</tbody>
        </table>
        <div class="toolbar">
            <button class="primary" on:click=compute aria-label="Compute the homography">"Compute"</button>
            <button on:click=clear aria-label="Clear the image points">"Clear"</button>
            <button on:click=save disabled=move || toml.get().is_none() aria-label="Download cam.toml">"Download cam.toml"</button>
        </div>
        <pre class="toml" data-testid="toml">{move || toml.get()}</pre>
    }
}
