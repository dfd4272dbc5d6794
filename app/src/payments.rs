//! The dashboard's payment report: per participant, the platform id, work, gold and attention
//! results, time on task, consent and completion, and the approve/review suggestion with why.

use leptos::prelude::*;
use scenerisk_core::wire::{PaymentRow, Suggestion};

/// Milliseconds as seconds to one decimal, or a dash.
fn seconds(ms: Option<i64>) -> String {
    ms.map_or_else(|| "–".to_owned(), |ms| format!("{:.1} s", ms as f64 / 1000.0))
}

/// The participant's label: its platform id when it has one, else its name; with its id.
pub fn participant_label(row: &PaymentRow) -> String {
    let who = row.external_id.as_deref().unwrap_or(&row.name);
    format!("{who} (#{})", row.annotator_id)
}

/// The suggestion as shown: "approve", or "review: why".
pub fn suggestion_text(row: &PaymentRow) -> String {
    match row.suggestion {
        Suggestion::Approve => "approve".into(),
        Suggestion::Review => format!("review: {}", row.reasons),
    }
}

/// The payment report's table.
#[component]
pub fn PaymentTable(rows: Signal<Vec<PaymentRow>>) -> impl IntoView {
    let body = move || {
        rows.get()
            .into_iter()
            .map(|r| {
                let gold = r
                    .gold_score
                    .map_or_else(|| "–".to_owned(), |s| format!("{:.0} %", s * 100.0));
                let yes = |t: Option<i64>| if t.is_some() { "yes" } else { "no" };
                let class = match r.suggestion {
                    Suggestion::Approve => "approve",
                    Suggestion::Review => "review",
                };
                view! {
                    <tr data-external-id=r.external_id.clone().unwrap_or_default()>
                        <td>{participant_label(&r)}</td>
                        <td>{r.blind_ratings}</td>
                        <td>{gold}</td>
                        <td>{format!("{} of {}", r.attention_failed, r.attention_rated)}</td>
                        <td>{seconds(r.median_time_on_task_ms)}</td>
                        <td>{seconds(Some(r.total_time_on_task_ms))}</td>
                        <td>{yes(r.consented_at)}</td>
                        <td>{yes(r.completed_at)}</td>
                        <td>{yes(r.code_shown_at)}</td>
                        <td class=class>{suggestion_text(&r)}</td>
                    </tr>
                }
            })
            .collect_view()
    };
    view! {
        <table data-testid="payments">
            <caption>"Payment report: approve the platform's submissions by participant id"</caption>
            <thead><tr>
                <th scope="col">"participant"</th><th scope="col">"blind ratings"</th><th scope="col">"gold score"</th>
                <th scope="col">"attention failed"</th><th scope="col">"median time"</th><th scope="col">"total time"</th>
                <th scope="col">"consented"</th><th scope="col">"finished"</th><th scope="col">"code shown"</th>
                <th scope="col">"suggestion"</th>
            </tr></thead>
            <tbody>{body}</tbody>
        </table>
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wasm_bindgen_test::wasm_bindgen_test;

    fn row(external_id: Option<&str>, suggestion: Suggestion, reasons: &str) -> PaymentRow {
        PaymentRow {
            annotator_id: 7,
            name: "annotator-ab12cd".into(),
            external_id: external_id.map(str::to_owned),
            study_id: None,
            session_id: None,
            blind_ratings: 3,
            gold_rated: 0,
            gold_passed: 0,
            gold_score: None,
            attention_rated: 0,
            attention_failed: 0,
            median_time_on_task_ms: None,
            total_time_on_task_ms: 0,
            fast_ratings: 0,
            straight_lined: false,
            consented_at: None,
            started_at: 0,
            completed_at: None,
            code_shown_at: None,
            paused: false,
            revoked: false,
            suggestion,
            reasons: reasons.into(),
        }
    }

    #[wasm_bindgen_test]
    fn a_participant_is_named_by_its_platform_id_and_a_review_says_why() {
        let r = row(Some("PID9"), Suggestion::Review, "did not finish");
        assert_eq!(participant_label(&r), "PID9 (#7)");
        assert_eq!(suggestion_text(&r), "review: did not finish");
        let r = row(None, Suggestion::Approve, "");
        assert_eq!(
            (participant_label(&r).as_str(), suggestion_text(&r).as_str()),
            ("annotator-ab12cd (#7)", "approve")
        );
    }
}
