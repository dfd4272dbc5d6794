//! The crowd-platform bodies: a join carrying the participant's platform ids, and where a
//! participant stands in the study (`GET /api/v1/me`).

use serde::{Deserialize, Serialize};

/// `POST /api/v1/join`: the invite token, an optional display name and the ids a crowd platform
/// put in the study link (Prolific's `PROLIFIC_PID`, `STUDY_ID`, `SESSION_ID`; Mechanical Turk's
/// `workerId`, `hitId`, `assignmentId`; or a generic `pid`).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JoinRequest {
    /// The invite token from the link.
    pub invite_token: String,
    /// Display name (optional; the external id stands in for it when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// The participant's platform id: one annotator per external id per campaign.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub external_id: Option<String>,
    /// The platform's study (Prolific `STUDY_ID`, MTurk `hitId`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub study_id: Option<String>,
    /// The platform's session (Prolific `SESSION_ID`, MTurk `assignmentId`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub session_id: Option<String>,
}

/// The answer of `POST /api/v1/join`: 201 for a new annotator, 200 when the external id joined
/// before (`resumed`, the same annotator with a fresh token).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Joined {
    /// The annotator's bearer token.
    pub token: String,
    /// Annotator id.
    pub annotator_id: i64,
    /// The campaign joined.
    pub campaign_id: i64,
    /// Display name.
    pub name: String,
    /// Whether this external id had joined before.
    pub resumed: bool,
    /// The platform id it joined with.
    pub external_id: Option<String>,
}

/// The query parameters each platform's id arrives in, in order of preference, per field.
pub const EXTERNAL_ID_PARAMS: [&str; 3] = ["PROLIFIC_PID", "workerId", "pid"];
/// The query parameters of the study id.
pub const STUDY_ID_PARAMS: [&str; 2] = ["STUDY_ID", "hitId"];
/// The query parameters of the session id.
pub const SESSION_ID_PARAMS: [&str; 2] = ["SESSION_ID", "assignmentId"];

impl JoinRequest {
    /// A join with `invite_token` and the platform ids found in `query` (a URL query string
    /// without the `?`, as `location.search` gives it after its first character); empty values
    /// are ignored, `+` and `%XX` are decoded.
    pub fn from_query(invite_token: &str, query: &str) -> Self {
        let pairs: Vec<(String, String)> = query
            .split('&')
            .filter_map(|pair| pair.split_once('='))
            .map(|(k, v)| (decode(k), decode(v)))
            .filter(|(_, v)| !v.trim().is_empty())
            .collect();
        let first = |names: &[&str]| {
            names
                .iter()
                .find_map(|name| pairs.iter().find(|(k, _)| k == name).map(|(_, v)| v.trim().to_owned()))
        };
        Self {
            invite_token: invite_token.to_owned(),
            name: None,
            external_id: first(&EXTERNAL_ID_PARAMS),
            study_id: first(&STUDY_ID_PARAMS),
            session_id: first(&SESSION_ID_PARAMS),
        }
    }
}

/// Where an annotator stands in its campaign's study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StudyState {
    /// Still rating.
    Rating,
    /// Rated the quota, or the campaign had nothing left for it: the completion code is shown.
    Finished,
    /// Paused for a low gold or attention score: the study ended without a code.
    ScreenedOut,
    /// The campaign's time limit passed before the quota was rated.
    TimeUp,
    /// The campaign asks for consent the annotator has not given yet.
    Consent,
    /// The annotator declined the consent: the study ended without a code.
    Declined,
}

/// `POST /api/v1/consent`: the participant's answer to the campaign's consent text.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConsentAnswer {
    /// Accepted (true) or declined (false).
    pub accept: bool,
}

/// `GET /api/v1/me` for the admin token: `{"role": "admin"}`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct AdminMe {
    /// Always `admin`.
    pub role: String,
}

impl Default for AdminMe {
    fn default() -> Self {
        Self { role: "admin".into() }
    }
}

/// `GET /api/v1/me` for an annotator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Me {
    /// Always `annotator` here (the admin gets `{role: "admin"}`).
    pub role: String,
    /// Annotator id.
    pub annotator_id: i64,
    /// Its campaign.
    pub campaign_id: i64,
    /// Display name.
    pub name: String,
    /// Paused for a low gold score.
    pub paused: bool,
    /// The platform id it joined with.
    #[serde(default)]
    pub external_id: Option<String>,
    /// Clips whose blind rating is stored (gold clips included).
    pub rated: i64,
    /// The campaign's quota of blind ratings per participant.
    #[serde(default)]
    pub quota: Option<i64>,
    /// Where it stands.
    pub state: StudyState,
    /// The completion code: only once `state` is `finished`.
    #[serde(default)]
    pub completion_code: Option<String>,
    /// The platform's completion URL: only once `state` is `finished`.
    #[serde(default)]
    pub completion_url: Option<String>,
    /// What to tell the participant when the study ended for it.
    #[serde(default)]
    pub message: Option<String>,
    /// When it accepted the consent text.
    #[serde(default)]
    pub consented_at: Option<i64>,
    /// Where to send it back to the platform: only once it declined or was screened out.
    #[serde(default)]
    pub returned_url: Option<String>,
    /// Seconds after which the end page goes to `completion_url` by itself: only with it.
    #[serde(default)]
    pub redirect_seconds: Option<i64>,
}

/// What the payment report suggests for one participant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Suggestion {
    /// Nothing found against the work: approve it.
    Approve,
    /// Look before approving (the reasons say why).
    Review,
}

/// One participant of `GET /api/v1/campaigns/{id}/participants` (the payment report).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PaymentRow {
    /// Annotator id.
    pub annotator_id: i64,
    /// Display name.
    pub name: String,
    /// The platform id (Prolific PID, MTurk worker id).
    pub external_id: Option<String>,
    /// The platform's study id (Prolific study, MTurk HIT).
    pub study_id: Option<String>,
    /// The platform's session id (Prolific session, MTurk assignment).
    pub session_id: Option<String>,
    /// Current blind ratings, gold clips included.
    pub blind_ratings: usize,
    /// Gold clips rated.
    pub gold_rated: usize,
    /// Of those, within tolerance.
    pub gold_passed: usize,
    /// gold_passed / gold_rated (attention checks not included).
    pub gold_score: Option<f64>,
    /// Attention checks rated.
    pub attention_rated: usize,
    /// Of those, failed (outside their tolerance).
    pub attention_failed: usize,
    /// Median time on task of the blind ratings, ms.
    pub median_time_on_task_ms: Option<i64>,
    /// Total time on task of the blind ratings, ms.
    pub total_time_on_task_ms: i64,
    /// Blind ratings given in under the report's "implausibly fast" time.
    pub fast_ratings: usize,
    /// Every blind rating of a plain clip has the same value (with enough of them to tell).
    pub straight_lined: bool,
    /// When it accepted the campaign's consent text, if it did.
    pub consented_at: Option<i64>,
    /// When it joined, ms since the epoch.
    pub started_at: i64,
    /// When it finished (quota rated or nothing left), if it did.
    pub completed_at: Option<i64>,
    /// When the completion code was first shown to it, if it was.
    pub code_shown_at: Option<i64>,
    /// Paused for a low gold score.
    pub paused: bool,
    /// Its access revoked by the owner.
    pub revoked: bool,
    /// Approve or review.
    pub suggestion: Suggestion,
    /// Why review, `; `-separated (empty for approve).
    pub reasons: String,
}

/// Percent-decodes a query component (`+` is a space); invalid escapes are kept as they are.
fn decode(text: &str) -> String {
    let bytes = text.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            b'+' => out.push(b' '),
            b'%' if i + 2 < bytes.len() => {
                let hex = std::str::from_utf8(&bytes[i + 1..i + 3]).ok();
                match hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                    Some(b) => {
                        out.push(b);
                        i += 2;
                    }
                    None => out.push(b'%'),
                }
            }
            b => out.push(b),
        }
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prolific_ids_are_read_from_the_query() {
        let join = JoinRequest::from_query("t", "PROLIFIC_PID=abc123&STUDY_ID=s%2D1&SESSION_ID=x+y&other=1");
        assert_eq!(join.external_id.as_deref(), Some("abc123"));
        assert_eq!(join.study_id.as_deref(), Some("s-1"));
        assert_eq!(join.session_id.as_deref(), Some("x y"));
    }

    #[test]
    fn mturk_ids_and_empty_values() {
        let join = JoinRequest::from_query("t", "workerId=W1&hitId=&assignmentId=A9&pid=ignored");
        assert_eq!(join.external_id.as_deref(), Some("W1"));
        assert_eq!(join.study_id, None, "an empty value is no id");
        assert_eq!(join.session_id.as_deref(), Some("A9"));
        assert_eq!(
            JoinRequest::from_query("t", "pid=%zz").external_id.as_deref(),
            Some("%zz")
        );
    }
}
