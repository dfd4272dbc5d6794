//! A campaign as the server stores and lists it, and its invite links.

use serde::{Deserialize, Serialize};

use crate::consensus::DynamicOverlap;
use crate::labels::LabelRule;

/// A campaign (`GET /campaigns`, `GET /campaigns/{id}`, the answer of `POST /campaigns`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Campaign {
    /// Campaign id.
    pub id: i64,
    /// Display name.
    pub name: String,
    /// Instructions shown to annotators.
    pub instructions: String,
    /// Completed blind ratings wanted per (non-gold) clip: k (under dynamic overlap its `max`).
    pub overlap: i64,
    /// Fewer ratings where the label is settled early: `{min, max, confidence}` (`max` = `overlap`).
    pub dynamic_overlap: Option<DynamicOverlap>,
    /// Whether clips whose stored model risk is nearest 0.5 are handed out first.
    pub model_aware_order: bool,
    /// Fraction of assignments after the first three that are gold clips.
    pub gold_rate: f64,
    /// Pause annotators whose gold score falls below this (after 3 gold ratings).
    pub gold_pause_below: Option<f64>,
    /// The binarisation rule, e.g. `gt0`.
    pub label_rule: String,
    /// Lease length in seconds.
    pub lease_seconds: i64,
    /// Model file used for predictions, if any.
    pub model_file: Option<String>,
    /// Whether the web app unlocks the blind rating only after the clip played through once.
    pub require_full_play: bool,
    /// Blind ratings (gold clips included) after which a participant is done.
    pub quota: Option<i64>,
    /// Minutes after joining after which no more clips are handed out.
    pub time_limit_minutes: Option<i64>,
    /// The code a participant who finished is shown (`GET /me`; never before): only the admin
    /// sees it here.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub completion_code: Option<String>,
    /// The platform's completion URL the finished participant's button leads to.
    pub completion_url: Option<String>,
    /// What a participant paused for a low gold score is told.
    pub screened_out_message: Option<String>,
    /// The consent a participant must accept before the instructions, if any.
    pub consent_text: Option<String>,
    /// Where a participant who declines (or is screened out) is sent back to the platform.
    pub returned_url: Option<String>,
    /// Failed attention checks that pause a participant.
    pub attention_fail_limit: Option<i64>,
    /// Seconds after showing the code before the page goes to `completion_url` by itself.
    pub completion_redirect_seconds: Option<i64>,
}

impl Campaign {
    /// The parsed label rule (validated on creation).
    pub fn rule(&self) -> LabelRule {
        self.label_rule.parse().unwrap_or_default()
    }

    /// The campaign as an annotator may see it: without the completion code (that comes only
    /// from `GET /me`, once finished).
    pub fn without_completion_code(mut self) -> Self {
        self.completion_code = None;
        self
    }
}

/// `POST /campaigns/{id}/invites`: a new invite link (the token is shown only here).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CreatedInvite {
    /// The token the link carries.
    pub invite_token: String,
    /// The invite's id in the invite list (16 hex digits).
    pub invite_id: String,
    /// The link to hand out: `{public url}/join/{token}`.
    pub url: String,
    /// Joins the link admits, `None` for no limit.
    pub max_uses: Option<i64>,
}

/// One invite of `GET /campaigns/{id}/invites`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Invite {
    /// The invite's id (16 hex digits; not the token).
    pub invite_id: String,
    /// Joins through it so far.
    pub joins: i64,
    /// Joins it admits, `None` for no limit.
    pub max_uses: Option<i64>,
    /// When it was created, ms since the epoch.
    pub created_at: i64,
    /// When it was revoked, if it was.
    pub revoked_at: Option<i64>,
}

/// The body of `POST /invites/check`: the invite link's token, asked about without joining.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InviteCheckRequest {
    /// The token of the invite link.
    pub invite_token: String,
}

/// `POST /invites/check`: the campaign a usable invite leads to.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct InviteCheck {
    /// The campaign's name.
    pub campaign: String,
    /// Joins left, `None` for no limit.
    pub uses_left: Option<i64>,
}
