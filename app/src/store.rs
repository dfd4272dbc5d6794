//! Browser storage (localStorage): tokens and the rating queue survive reloads.

use scenerisk_core::wire::Uuid;
use serde::{Deserialize, Serialize};

/// localStorage key of the annotator session.
pub const ANNOTATOR_KEY: &str = "scenerisk.annotator";
/// localStorage key of the admin token.
pub const ADMIN_KEY: &str = "scenerisk.admin_token";
/// localStorage key of the dashboard's last opened campaign.
pub const ADMIN_CAMPAIGN_KEY: &str = "scenerisk.admin_campaign";
/// localStorage key of the clip the annotator holds (shown again after an offline reload).
pub const HELD_KEY: &str = "scenerisk.held";
/// localStorage key of the campaign's model file (the reveal's fallback, offline too).
pub const MODEL_KEY: &str = "scenerisk.model_url";
/// localStorage key of the unacknowledged submissions.
pub const QUEUE_KEY: &str = "scenerisk.queue";

/// What joining returned, kept so that a reload stays logged in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Annotator {
    /// Bearer token.
    pub token: String,
    /// Annotator id.
    pub annotator_id: i64,
    /// Campaign joined.
    pub campaign_id: i64,
    /// Display name.
    pub name: String,
}

impl From<scenerisk_core::wire::Joined> for Annotator {
    fn from(joined: scenerisk_core::wire::Joined) -> Self {
        Self {
            token: joined.token,
            annotator_id: joined.annotator_id,
            campaign_id: joined.campaign_id,
            name: joined.name,
        }
    }
}

fn storage() -> Option<web_sys::Storage> {
    web_sys::window()?.local_storage().ok()?
}

/// Reads a key.
pub fn get(key: &str) -> Option<String> {
    storage()?.get_item(key).ok()?
}

/// Writes a key (ignores a full or missing storage).
pub fn set(key: &str, value: &str) {
    if let Some(s) = storage() {
        let _ = s.set_item(key, value);
    }
}

/// Removes a key.
pub fn remove(key: &str) {
    if let Some(s) = storage() {
        let _ = s.remove_item(key);
    }
}

/// Reads a JSON value.
pub fn get_json<T: for<'de> Deserialize<'de>>(key: &str) -> Option<T> {
    serde_json::from_str(&get(key)?).ok()
}

/// Writes a JSON value.
pub fn set_json<T: Serialize>(key: &str, value: &T) {
    if let Ok(text) = serde_json::to_string(value) {
        set(key, &text);
    }
}

/// The stored annotator session.
pub fn annotator() -> Option<Annotator> {
    get_json(ANNOTATOR_KEY)
}

/// The stored admin token.
pub fn admin_token() -> Option<String> {
    get(ADMIN_KEY).filter(|t| !t.is_empty())
}

/// A new random UUID v4 (from `crypto.randomUUID`).
pub fn uuid_v4() -> Uuid {
    let crypto = web_sys::window().and_then(|w| w.crypto().ok()).expect("window.crypto");
    Uuid::parse_str(&crypto.random_uuid()).expect("crypto.randomUUID gives a UUID")
}
