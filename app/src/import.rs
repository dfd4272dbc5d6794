//! The dashboard's clip import: a file picked in the browser, all or nothing unless "skip bad
//! lines" is ticked, every bad line listed as `file:line: field: message`.

use leptos::prelude::*;
use leptos::task::spawn_local;
use scenerisk_core::wire::ImportReport;
use wasm_bindgen::{JsCast, JsValue};
use wasm_bindgen_futures::JsFuture;

use crate::api;

/// The bad lines of an import as the file's own locations: the server names the body `body`
/// (`body:LINE (clip ID): field: message`, one problem per text line); each becomes
/// `FILE:LINE: field: message (clip ID)`.
pub fn error_lines(file: &str, line: usize, message: &str) -> Vec<String> {
    message
        .lines()
        .filter(|m| !m.trim().is_empty())
        .map(|m| {
            let rest = m
                .strip_prefix(&format!("body:{line}"))
                .filter(|r| r.starts_with([' ', ':']))
                .unwrap_or(m);
            let (clip, rest) = match rest.strip_prefix(" (clip ").or_else(|| rest.strip_prefix("clip ")) {
                Some(r) => match r.split_once("): ").or_else(|| r.split_once(": ")) {
                    Some((id, after)) => (Some(id), after),
                    None => (None, rest),
                },
                None => (None, rest.strip_prefix(": ").unwrap_or(rest)),
            };
            match clip {
                Some(id) => format!("{file}:{line}: {rest} (clip {id})"),
                None => format!("{file}:{line}: {rest}"),
            }
        })
        .collect()
}

/// What an import's answer says, for the dashboard.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Outcome {
    /// One sentence: what was imported and what was not.
    pub summary: String,
    /// Every bad line, located in the picked file.
    pub bad: Vec<String>,
    /// Whether some clips were stored.
    pub imported: bool,
    /// Whether it failed (nothing imported because of bad lines, or a refused request).
    pub failed: bool,
}

/// The server's answer to an import from its status and body text: the report (2xx, or a 422
/// that lists the bad lines) with the status, or why the request was refused.
pub fn answer_of(status: u16, text: &str) -> Result<(u16, ImportReport), api::Fail> {
    match serde_json::from_str::<ImportReport>(text) {
        Ok(report) if (200..300).contains(&status) || status == 422 => Ok((status, report)),
        _ => Err(api::fail_of(status, text)),
    }
}

/// The outcome of importing `file`, from the server's answer.
pub fn outcome(file: &str, answer: Result<(u16, ImportReport), api::Fail>) -> Outcome {
    let (status, report) = match answer {
        Ok(answer) => answer,
        Err(e) => {
            return Outcome {
                summary: format!("{file}: import failed: {e}"),
                failed: true,
                ..Outcome::default()
            };
        }
    };
    let bad: Vec<String> = report
        .errors
        .iter()
        .flat_map(|e| error_lines(file, e.line, &e.message))
        .collect();
    let (n, imported) = (report.errors.len(), report.imported);
    match status {
        422 => Outcome {
            summary: format!(
                "{file}: nothing was imported because {n} line(s) are bad (tick \"skip bad lines\" to import the good ones):"
            ),
            bad,
            imported: false,
            failed: true,
        },
        _ if n == 0 => Outcome {
            summary: format!("{file}: imported {imported} clip(s)."),
            bad,
            imported: imported > 0,
            failed: false,
        },
        _ => Outcome {
            summary: format!("{file}: imported {imported} clip(s); skipped {n} bad line(s):"),
            bad,
            imported: imported > 0,
            failed: false,
        },
    }
}

/// Posts `text` as JSON Lines to `url`; the report comes back with a 422 too (it lists the bad
/// lines, which `api::send` does not hand back).
async fn post_lines(url: &str, token: &str, text: String) -> Result<(u16, ImportReport), api::Fail> {
    let js = |e: JsValue| api::Fail::new(0, e.as_string().unwrap_or_else(|| format!("{e:?}")));
    let init = web_sys::RequestInit::new();
    init.set_method("POST");
    let headers = web_sys::Headers::new().map_err(js)?;
    headers
        .append("Authorization", &format!("Bearer {token}"))
        .map_err(js)?;
    headers.append("Content-Type", "application/x-ndjson").map_err(js)?;
    init.set_headers(&headers);
    init.set_body(&JsValue::from_str(&text));
    let request = web_sys::Request::new_with_str_and_init(url, &init).map_err(js)?;
    let window = web_sys::window().ok_or_else(|| api::Fail::new(0, "no window"))?;
    let response: web_sys::Response = JsFuture::from(window.fetch_with_request(&request))
        .await
        .map_err(js)?
        .unchecked_into();
    let body = JsFuture::from(response.text().map_err(js)?).await.map_err(js)?;
    answer_of(response.status(), &body.as_string().unwrap_or_default())
}

/// The file picker with its "skip bad lines" choice and the last import's outcome; calls
/// `on_imported` once clips were stored and `on_rejected` when the token was refused.
#[component]
pub fn ImportClips(
    id: i64,
    token: String,
    on_imported: Callback<()>,
    on_rejected: Callback<api::Fail>,
) -> impl IntoView {
    let token = StoredValue::new(token);
    let skip = RwSignal::new(false);
    let result = RwSignal::new(None::<Outcome>);
    let busy = RwSignal::new(false);
    let file = NodeRef::<leptos::html::Input>::new();
    let import = move |_| {
        let Some(input) = file.get() else { return };
        let mode = if skip.get_untracked() { "skip" } else { "atomic" };
        busy.set(true);
        spawn_local(async move {
            if let Some((name, text)) = crate::read_file(&input).await {
                let url = format!("/api/v1/campaigns/{id}/clips?mode={mode}");
                let answer = post_lines(&url, &token.get_value(), text).await;
                if let Err(e) = &answer
                    && (e.status == 401 || e.status == 403)
                {
                    on_rejected.run(e.clone());
                }
                let shown = outcome(&name, answer);
                if shown.imported {
                    on_imported.run(());
                }
                result.set(Some(shown));
            }
            // The same file can be picked again (after ticking "skip bad lines").
            input.set_value("");
            busy.set(false);
        });
    };
    let report = move || {
        result.get().map(|o| {
            let bad = o.bad.into_iter().map(|b| view! { <li><code>{b}</code></li> }).collect_view();
            view! {
                <div class=if o.failed { "load-report error-box" } else { "load-report" } data-testid="imported" role="status">
                    <p>{o.summary}</p>
                    <ul class="rejected" data-testid="import-errors">{bad}</ul>
                </div>
            }
        })
    };
    view! {
        <h2>"Import clips"</h2>
        <div class="toolbar">
            <input type="file" accept=".jsonl,application/x-ndjson" node_ref=file on:change=import disabled=move || busy.get() aria-label="Import clips (JSON Lines)" />
            <label><input type="checkbox" bind:checked=skip aria-label="Skip bad lines" />" skip bad lines (import the good ones)"</label>
        </div>
        <p class="muted">"By default nothing is imported when any line is bad, as "<code>"scenerisk campaign import"</code>" does."</p>
        {report}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;
    use wasm_bindgen_test::wasm_bindgen_test;

    #[wasm_bindgen_test]
    fn a_parser_error_is_located_in_the_picked_file() {
        assert_eq!(
            error_lines("mine.jsonl", 2, "body:2 (clip c1): frames[0].t: not a finite number"),
            ["mine.jsonl:2: frames[0].t: not a finite number (clip c1)"]
        );
        assert_eq!(
            error_lines("mine.jsonl", 7, "body:7: invalid JSON: EOF while parsing"),
            ["mine.jsonl:7: invalid JSON: EOF while parsing"]
        );
    }

    #[wasm_bindgen_test]
    fn every_problem_of_a_line_is_listed() {
        let message = "body:3 (clip a): ego_id: no such object\nbody:3 (clip a): frames[1].t: not increasing";
        assert_eq!(
            error_lines("f.jsonl", 3, message),
            [
                "f.jsonl:3: ego_id: no such object (clip a)",
                "f.jsonl:3: frames[1].t: not increasing (clip a)"
            ]
        );
    }

    #[wasm_bindgen_test]
    fn a_duplicate_names_its_clip() {
        assert_eq!(
            error_lines("f.jsonl", 4, "clip x-1: clip_id already imported in this campaign"),
            ["f.jsonl:4: clip_id already imported in this campaign (clip x-1)"]
        );
    }

    #[wasm_bindgen_test]
    fn a_refused_atomic_import_lists_every_bad_line_and_imports_nothing() {
        let body = json!({"mode": "atomic", "imported": 0, "errors": [
            {"line": 2, "message": "body:2 (clip b): lanes: missing field `lanes`"},
            {"line": 4, "message": "body:4: invalid JSON: expected value"},
        ]});
        let o = outcome("f.jsonl", answer_of(422, &body.to_string()));
        assert!(o.failed && !o.imported);
        assert!(
            o.summary.contains("nothing was imported because 2 line(s) are bad"),
            "{}",
            o.summary
        );
        assert_eq!(
            o.bad,
            [
                "f.jsonl:2: lanes: missing field `lanes` (clip b)",
                "f.jsonl:4: invalid JSON: expected value"
            ]
        );
    }

    #[wasm_bindgen_test]
    fn a_skipping_import_says_how_many_were_stored() {
        let body = json!({"mode": "skip", "imported": 3, "errors": [{"line": 1, "message": "body:1: x"}]});
        let o = outcome("f.jsonl", answer_of(200, &body.to_string()));
        assert!(o.imported && !o.failed);
        assert_eq!(o.summary, "f.jsonl: imported 3 clip(s); skipped 1 bad line(s):");
        let too_big = json!({"error": {"code": "too_large", "message": "too big"}});
        let refused = outcome("f.jsonl", answer_of(413, &too_big.to_string()));
        assert_eq!(refused.summary, "f.jsonl: import failed: too big (413)");
    }
}
