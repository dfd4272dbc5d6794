//! The dashboard's new-campaign form (every field `POST /api/v1/campaigns` takes, with the
//! server's defaults and bounds) and the chosen campaign's settings.

use leptos::prelude::*;
use leptos::task::spawn_local;
use serde_json::{Map, Value, json};

use crate::api;
use crate::budget::BudgetDraft;

pub use scenerisk_core::wire::Campaign;

/// Largest overlap the server accepts.
pub const MAX_OVERLAP: i64 = 50;
/// Longest lease the server accepts, seconds (a week).
pub const MAX_LEASE_SECONDS: i64 = 7 * 24 * 3600;

/// What the new-campaign form holds, as typed.
#[derive(Debug, Clone, PartialEq)]
pub struct Draft {
    /// Name.
    pub name: String,
    /// Instructions (may be empty).
    pub instructions: String,
    /// Overlap, a whole number.
    pub overlap: String,
    /// Gold rate in 0..=1.
    pub gold_rate: String,
    /// Gold pause threshold in 0..=1, empty for none.
    pub gold_pause_below: String,
    /// `gt0`, `ge0` or `top`.
    pub rule: String,
    /// The `top` rule's percentage.
    pub top_q: String,
    /// Lease seconds, a whole number.
    pub lease_seconds: String,
    /// Model file URL, empty for the app's default.
    pub model_file: String,
    /// Require one full play before rating.
    pub require_full_play: bool,
    /// The crowd-study settings, as typed (each empty for none).
    pub study: StudyDraft,
    /// Dynamic overlap and model-aware order, as typed.
    pub budget: BudgetDraft,
}

/// The crowd-study settings of the new-campaign form, as typed; empty means unset.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StudyDraft {
    /// Blind ratings per participant.
    pub quota: String,
    /// Time limit in minutes.
    pub time_limit_minutes: String,
    /// Completion code.
    pub completion_code: String,
    /// The platform's completion URL.
    pub completion_url: String,
    /// What a screened-out participant is told.
    pub screened_out_message: String,
    /// Consent text.
    pub consent_text: String,
    /// Where a participant who declines is sent back.
    pub returned_url: String,
    /// Failed attention checks that pause.
    pub attention_fail_limit: String,
    /// Seconds before the automatic redirect to the completion URL.
    pub completion_redirect_seconds: String,
}

impl StudyDraft {
    /// Adds the fields that were filled in to `body`.
    fn add_to(&self, body: &mut Map<String, Value>) -> Result<(), String> {
        for (field, text) in [
            ("quota", &self.quota),
            ("time_limit_minutes", &self.time_limit_minutes),
            ("attention_fail_limit", &self.attention_fail_limit),
            ("completion_redirect_seconds", &self.completion_redirect_seconds),
        ] {
            if !text.trim().is_empty() {
                body.insert(
                    field.into(),
                    json!(number::<i64>(field, text, "a whole number or nothing")?),
                );
            }
        }
        for (field, text) in [
            ("completion_code", &self.completion_code),
            ("completion_url", &self.completion_url),
            ("returned_url", &self.returned_url),
        ] {
            if !text.trim().is_empty() {
                body.insert(field.into(), json!(text.trim()));
            }
        }
        for (field, text) in [
            ("screened_out_message", &self.screened_out_message),
            ("consent_text", &self.consent_text),
        ] {
            if !text.trim().is_empty() {
                body.insert(field.into(), json!(text));
            }
        }
        Ok(())
    }
}

impl Default for Draft {
    /// The server's defaults.
    fn default() -> Self {
        Self {
            name: String::new(),
            instructions: String::new(),
            overlap: "5".into(),
            gold_rate: "0.1".into(),
            gold_pause_below: String::new(),
            rule: "gt0".into(),
            top_q: "10".into(),
            lease_seconds: "600".into(),
            model_file: String::new(),
            require_full_play: false,
            study: StudyDraft::default(),
            budget: BudgetDraft::default(),
        }
    }
}

/// A number typed into `field`, or what is wrong with it.
fn number<T: std::str::FromStr>(field: &str, text: &str, what: &str) -> Result<T, String> {
    text.trim()
        .parse()
        .map_err(|_| format!("{field}: expected {what}, got {:?}", text.trim()))
}

impl Draft {
    /// The `POST /api/v1/campaigns` body; optional fields left empty are left out, and
    /// `require_full_play` is sent only when ticked (servers without it refuse unknown fields).
    pub fn body(&self) -> Result<Value, String> {
        let mut body = Map::new();
        body.insert("name".into(), json!(self.name.trim()));
        body.insert("instructions".into(), json!(self.instructions));
        body.insert(
            "overlap".into(),
            json!(number::<i64>("overlap", &self.overlap, "a whole number")?),
        );
        body.insert(
            "gold_rate".into(),
            json!(number::<f64>("gold_rate", &self.gold_rate, "a number")?),
        );
        if !self.gold_pause_below.trim().is_empty() {
            let t: f64 = number("gold_pause_below", &self.gold_pause_below, "a number or nothing")?;
            body.insert("gold_pause_below".into(), json!(t));
        }
        let rule = match self.rule.as_str() {
            "top" => format!("top:{}", number::<f64>("label_rule", &self.top_q, "a percentage")?),
            other => other.to_owned(),
        };
        body.insert("label_rule".into(), json!(rule));
        let lease: i64 = number("lease_seconds", &self.lease_seconds, "a whole number of seconds")?;
        body.insert("lease_seconds".into(), json!(lease));
        if !self.model_file.trim().is_empty() {
            body.insert("model_file".into(), json!(self.model_file.trim()));
        }
        if self.require_full_play {
            body.insert("require_full_play".into(), json!(true));
        }
        self.study.add_to(&mut body)?;
        self.budget.add_to(&mut body)?;
        Ok(Value::Object(body))
    }
}

/// The settings of `c` as (label, value) rows, for the dashboard.
pub fn settings(c: &Campaign) -> Vec<(&'static str, String)> {
    let mut rows = vec![
        (
            "overlap",
            match c.dynamic_overlap {
                Some(_) => format!("at most {} ratings per clip", c.overlap),
                None => format!("{} ratings per clip", c.overlap),
            },
        ),
        ("gold rate", format!("{}", c.gold_rate)),
        (
            "pause below gold score",
            c.gold_pause_below.map_or_else(|| "never".to_owned(), |t| t.to_string()),
        ),
        ("label rule", c.label_rule.clone()),
        ("lease", format!("{} s", c.lease_seconds)),
        (
            "model file",
            c.model_file.clone().unwrap_or_else(|| "the app's default".to_owned()),
        ),
    ];
    rows.extend(crate::budget::settings(c.dynamic_overlap, c.model_aware_order));
    rows.push((
        "full play before rating",
        if c.require_full_play {
            "required"
        } else {
            "not required"
        }
        .into(),
    ));
    if let Some(quota) = c.quota {
        rows.push(("quota", format!("{quota} blind ratings per participant")));
    }
    if let Some(minutes) = c.time_limit_minutes {
        rows.push(("time limit", format!("{minutes} min")));
    }
    if let Some(code) = &c.completion_code {
        rows.push(("completion code", code.clone()));
    }
    if let Some(url) = &c.completion_url {
        rows.push(("completion URL", url.clone()));
    }
    if let Some(seconds) = c.completion_redirect_seconds {
        rows.push(("redirect to the completion URL", format!("after {seconds} s")));
    }
    if let Some(limit) = c.attention_fail_limit {
        rows.push(("pause after failed attention checks", limit.to_string()));
    }
    if c.consent_text.is_some() {
        rows.push(("consent", "asked before the instructions".into()));
    }
    rows.push((
        "instructions",
        if c.instructions.is_empty() {
            "none".to_owned()
        } else {
            c.instructions.clone()
        },
    ));
    rows
}

/// The chosen campaign's settings as a definition list.
#[component]
pub fn Settings(campaign: Campaign) -> impl IntoView {
    let rows = settings(&campaign)
        .into_iter()
        .map(|(k, v)| view! { <dt>{k}</dt><dd>{v}</dd> })
        .collect_view();
    view! {
        <section class="panel">
            <h2>{format!("Campaign #{} {}", campaign.id, campaign.name)}</h2>
            <dl class="settings" data-testid="campaign-settings">{rows}</dl>
        </section>
    }
}

/// The new-campaign form; `on_created` gets the stored campaign, `on_rejected` a refused token's
/// failure.
#[component]
pub fn NewCampaign(token: String, on_created: Callback<Campaign>, on_rejected: Callback<api::Fail>) -> impl IntoView {
    let token = StoredValue::new(token);
    let d = Draft::default();
    let name = RwSignal::new(d.name);
    let instructions = RwSignal::new(d.instructions);
    let overlap = RwSignal::new(d.overlap);
    let gold_rate = RwSignal::new(d.gold_rate);
    let gold_pause_below = RwSignal::new(d.gold_pause_below);
    let rule = RwSignal::new(d.rule);
    let top_q = RwSignal::new(d.top_q);
    let lease_seconds = RwSignal::new(d.lease_seconds);
    let model_file = RwSignal::new(d.model_file);
    let full_play = RwSignal::new(false);
    let study = RwSignal::new(StudyDraft::default());
    let b = BudgetDraft::default();
    let (dynamic_min, dynamic_max, confidence) =
        (RwSignal::new(b.min), RwSignal::new(b.max), RwSignal::new(b.confidence));
    let model_aware = RwSignal::new(false);
    let error = RwSignal::new(String::new());
    let busy = RwSignal::new(false);
    let draft = move || Draft {
        name: name.get_untracked(),
        instructions: instructions.get_untracked(),
        overlap: overlap.get_untracked(),
        gold_rate: gold_rate.get_untracked(),
        gold_pause_below: gold_pause_below.get_untracked(),
        rule: rule.get_untracked(),
        top_q: top_q.get_untracked(),
        lease_seconds: lease_seconds.get_untracked(),
        model_file: model_file.get_untracked(),
        require_full_play: full_play.get_untracked(),
        study: study.get_untracked(),
        budget: BudgetDraft {
            min: dynamic_min.get_untracked(),
            max: dynamic_max.get_untracked(),
            confidence: confidence.get_untracked(),
            model_aware_order: model_aware.get_untracked(),
        },
    };
    let create = move || {
        let body = match draft().body() {
            Ok(b) => b,
            Err(e) => return error.set(e),
        };
        busy.set(true);
        spawn_local(async move {
            match api::post::<Campaign>("/api/v1/campaigns", Some(&token.get_value()), &body).await {
                Ok(c) => {
                    let d = Draft::default();
                    error.set(String::new());
                    name.set(d.name);
                    instructions.set(d.instructions);
                    overlap.set(d.overlap);
                    gold_rate.set(d.gold_rate);
                    gold_pause_below.set(d.gold_pause_below);
                    rule.set(d.rule);
                    top_q.set(d.top_q);
                    lease_seconds.set(d.lease_seconds);
                    model_file.set(d.model_file);
                    full_play.set(d.require_full_play);
                    study.set(d.study);
                    dynamic_min.set(d.budget.min);
                    dynamic_max.set(d.budget.max);
                    confidence.set(d.budget.confidence);
                    model_aware.set(d.budget.model_aware_order);
                    on_created.run(c);
                }
                Err(e) if e.status == 401 || e.status == 403 => on_rejected.run(e),
                Err(e) => error.set(format!("The server refused the campaign: {e}")),
            }
            busy.set(false);
        });
    };
    view! {
        <section class="panel">
            <h2>"New campaign"</h2>
            <form class="new-campaign" on:submit=move |ev| { ev.prevent_default(); create() }>
                <label>"Name " <input type="text" required=true maxlength="200" bind:value=name aria-label="New campaign name" /></label>
                <label class="wide">"Instructions for annotators "
                    <textarea rows="3" maxlength="20000" aria-label="Instructions" prop:value=move || instructions.get()
                        on:input=move |ev| instructions.set(event_target_value(&ev))></textarea>
                </label>
                <label>"Overlap (ratings per clip) " <input type="number" min="1" max=MAX_OVERLAP.to_string() step="1" required=true bind:value=overlap aria-label="Overlap" /></label>
                <label>"Gold rate " <input type="number" min="0" max="1" step="any" required=true bind:value=gold_rate aria-label="Gold rate" /></label>
                <label>"Pause below gold score " <input type="number" min="0" max="1" step="any" placeholder="never" bind:value=gold_pause_below aria-label="Pause below gold score" /></label>
                <label>"Label rule "
                    <select aria-label="Label rule" on:change=move |ev| rule.set(event_target_value(&ev))>
                        <option value="gt0" selected=move || rule.get() == "gt0">"risky if mean > 0 (gt0)"</option>
                        <option value="ge0" selected=move || rule.get() == "ge0">"risky if mean ≥ 0 (ge0)"</option>
                        <option value="gt0-debiased" selected=move || rule.get() == "gt0-debiased">"risky if the score without each rater's bias > 0 (gt0-debiased)"</option>
                        <option value="top" selected=move || rule.get() == "top">"the top Q% of clips (top:Q)"</option>
                    </select>
                </label>
                <label>"Q (%) " <input type="number" min="0" max="100" step="any" disabled=move || rule.get() != "top" bind:value=top_q aria-label="Top Q percent" /></label>
                <label>"Lease (seconds) " <input type="number" min="1" max=MAX_LEASE_SECONDS.to_string() step="1" required=true bind:value=lease_seconds aria-label="Lease seconds" /></label>
                <label class="wide">"Model file " <input type="text" maxlength="2048" placeholder="/models/default.srm (the app's default)" bind:value=model_file aria-label="Model file URL" /></label>
                <label class="wide"><input type="checkbox" bind:checked=full_play aria-label="Require one full play before rating" />" require one full play before rating"</label>
                <fieldset class="wide study">
                    <legend>"Rating budget (optional)"</legend>
                    <label>"Dynamic overlap: least ratings " <input type="number" min="1" step="1" placeholder="fixed overlap" bind:value=dynamic_min aria-label="Dynamic overlap: least ratings" /></label>
                    <label>"most ratings " <input type="number" min="1" step="1" bind:value=dynamic_max aria-label="Dynamic overlap: most ratings" /></label>
                    <label>"confidence " <input type="number" min="0.5" max="0.999" step="any" bind:value=confidence aria-label="Dynamic overlap: confidence" /></label>
                    <label class="wide"><input type="checkbox" bind:checked=model_aware aria-label="Model-aware order" />" hand out the clips the model is least sure of first (needs stored predictions)"</label>
                </fieldset>
                <StudyFields study=study />
                <p class="wide"><button type="submit" disabled=move || busy.get() || name.get().trim().is_empty() aria-label="Create campaign">"Create"</button>
                    " " <span class="error" role="alert" data-testid="campaign-error">{move || error.get()}</span></p>
            </form>
        </section>
    }
}

/// One text input of the crowd-study fieldset, bound to a field of `study`.
fn study_input(
    study: RwSignal<StudyDraft>,
    label: &'static str,
    kind: &'static str,
    placeholder: &'static str,
    field: fn(&mut StudyDraft) -> &mut String,
) -> impl IntoView {
    view! {
        <label>{label}" "
            <input type=kind placeholder=placeholder aria-label=label
                prop:value=move || study.with(|s| field(&mut s.clone()).clone())
                on:input=move |ev| study.update(|s| *field(s) = event_target_value(&ev)) />
        </label>
    }
}

/// The new-campaign form's crowd-study settings (Prolific, Mechanical Turk; see
/// docs/crowd-platforms.md).
#[component]
fn StudyFields(study: RwSignal<StudyDraft>) -> impl IntoView {
    view! {
        <fieldset class="wide study">
            <legend>"Crowd study (optional: Prolific, Mechanical Turk)"</legend>
            {study_input(study, "Quota (blind ratings per participant)", "number", "none", |s| &mut s.quota)}
            {study_input(study, "Time limit (minutes)", "number", "none", |s| &mut s.time_limit_minutes)}
            {study_input(study, "Completion code", "text", "e.g. C1A2B3C4", |s| &mut s.completion_code)}
            {study_input(study, "Completion URL", "url", "https://app.prolific.com/submissions/complete?cc=…", |s| &mut s.completion_url)}
            {study_input(study, "Redirect to it after (seconds)", "number", "no redirect", |s| &mut s.completion_redirect_seconds)}
            {study_input(study, "Return URL (declined or screened out)", "url", "none", |s| &mut s.returned_url)}
            {study_input(study, "Pause after failed attention checks", "number", "never", |s| &mut s.attention_fail_limit)}
            {study_input(study, "Message when screened out", "text", "the default message", |s| &mut s.screened_out_message)}
            <label class="wide">"Consent text (asked before the instructions) "
                <textarea rows="3" maxlength="20000" aria-label="Consent text" prop:value=move || study.with(|s| s.consent_text.clone())
                    on:input=move |ev| study.update(|s| s.consent_text = event_target_value(&ev))></textarea>
            </label>
        </fieldset>
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wasm_bindgen_test::wasm_bindgen_test;

    #[wasm_bindgen_test]
    fn the_default_draft_sends_the_server_defaults_and_no_optional_field() {
        let d = Draft {
            name: " lane changes ".into(),
            ..Draft::default()
        };
        assert_eq!(
            d.body().unwrap(),
            json!({"name": "lane changes", "instructions": "", "overlap": 5, "gold_rate": 0.1,
                   "label_rule": "gt0", "lease_seconds": 600})
        );
    }

    #[wasm_bindgen_test]
    fn every_field_is_sent_and_full_play_only_when_ticked() {
        let d = Draft {
            name: "c".into(),
            instructions: "Watch\nthe merge".into(),
            overlap: "3".into(),
            gold_rate: "0.25".into(),
            gold_pause_below: "0.5".into(),
            rule: "top".into(),
            top_q: "12.5".into(),
            lease_seconds: "90".into(),
            model_file: "/models/x.srm".into(),
            require_full_play: true,
            study: StudyDraft::default(),
            budget: BudgetDraft::default(),
        };
        assert_eq!(
            d.body().unwrap(),
            json!({"name": "c", "instructions": "Watch\nthe merge", "overlap": 3, "gold_rate": 0.25,
                   "gold_pause_below": 0.5, "label_rule": "top:12.5", "lease_seconds": 90,
                   "model_file": "/models/x.srm", "require_full_play": true})
        );
    }

    #[wasm_bindgen_test]
    fn the_study_fields_filled_in_are_sent() {
        let d = Draft {
            name: "study".into(),
            study: StudyDraft {
                quota: "20".into(),
                completion_code: " C0DE ".into(),
                completion_url: "https://app.prolific.com/submissions/complete?cc=C0DE".into(),
                consent_text: "I agree.".into(),
                ..StudyDraft::default()
            },
            ..Draft::default()
        };
        let body = d.body().unwrap();
        assert_eq!((&body["quota"], &body["completion_code"]), (&json!(20), &json!("C0DE")));
        assert_eq!(body["consent_text"], "I agree.");
        assert!(body.get("time_limit_minutes").is_none() && body.get("returned_url").is_none());
        let bad = Draft {
            study: StudyDraft {
                quota: "many".into(),
                ..StudyDraft::default()
            },
            ..Draft::default()
        };
        assert_eq!(
            bad.body().unwrap_err(),
            r#"quota: expected a whole number or nothing, got "many""#
        );
    }

    #[wasm_bindgen_test]
    fn dynamic_overlap_replaces_the_overlap_and_model_aware_order_is_sent_when_ticked() {
        let d = Draft {
            name: "budget".into(),
            budget: BudgetDraft {
                min: "3".into(),
                model_aware_order: true,
                ..BudgetDraft::default()
            },
            ..Draft::default()
        };
        let body = d.body().unwrap();
        assert!(body.get("overlap").is_none(), "{body}");
        assert_eq!(body["dynamic_overlap"], json!({"min": 3, "max": 9, "confidence": 0.8}));
        assert_eq!(body["model_aware_order"], true);
    }

    #[wasm_bindgen_test]
    fn a_number_that_is_not_one_names_its_field() {
        let d = Draft {
            overlap: "2.5".into(),
            ..Draft::default()
        };
        assert_eq!(d.body().unwrap_err(), r#"overlap: expected a whole number, got "2.5""#);
    }

    #[wasm_bindgen_test]
    fn settings_list_what_was_set() {
        let c = Campaign {
            id: 1,
            name: "c".into(),
            instructions: String::new(),
            overlap: 3,
            gold_rate: 0.0,
            gold_pause_below: None,
            label_rule: "ge0".into(),
            lease_seconds: 90,
            model_file: None,
            require_full_play: false,
            quota: None,
            time_limit_minutes: None,
            completion_code: None,
            completion_url: None,
            screened_out_message: None,
            consent_text: None,
            returned_url: None,
            attention_fail_limit: None,
            completion_redirect_seconds: None,
            dynamic_overlap: None,
            model_aware_order: false,
        };
        let rows = settings(&c);
        assert!(rows.contains(&("overlap", "3 ratings per clip".into())));
        assert!(rows.contains(&("lease", "90 s".into())));
        assert!(rows.contains(&("pause below gold score", "never".into())));
        assert!(rows.contains(&("full play before rating", "not required".into())));
    }
}
