//! Thin `fetch` wrapper for the `/api/v1` JSON API with bearer tokens.

use serde::de::DeserializeOwned;
use wasm_bindgen::{JsCast, JsValue};
use wasm_bindgen_futures::JsFuture;
use web_sys::{Request, RequestInit, Response};

/// A failed request: HTTP status (0 when the network failed) and a readable message.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Fail {
    /// HTTP status, 0 for a network error.
    pub status: u16,
    /// The server's `error.message`, or what went wrong.
    pub message: String,
    /// The server's `error.code` (such as `lease_reassigned`), empty when there is none.
    pub code: String,
}

impl Fail {
    /// A failure without a server error code.
    pub fn new(status: u16, message: impl Into<String>) -> Self {
        Self {
            status,
            message: message.into(),
            code: String::new(),
        }
    }

    /// Whether retrying later may help (network down, 5xx, 408, 429).
    pub fn transient(&self) -> bool {
        self.status == 0 || self.status >= 500 || self.status == 408 || self.status == 429
    }
}

impl std::fmt::Display for Fail {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.status {
            0 => write!(f, "network error: {}", self.message),
            s => write!(f, "{} ({s})", self.message),
        }
    }
}

fn js_err(e: JsValue) -> Fail {
    Fail::new(0, e.as_string().unwrap_or_else(|| format!("{e:?}")))
}

/// Sends a request; returns (status, body text) for 2xx, else a [`Fail`].
pub async fn send(
    method: &str,
    url: &str,
    token: Option<&str>,
    body: Option<(&str, String)>,
) -> Result<(u16, String), Fail> {
    let init = RequestInit::new();
    init.set_method(method);
    let headers = web_sys::Headers::new().map_err(js_err)?;
    if let Some(t) = token {
        headers
            .append("Authorization", &format!("Bearer {t}"))
            .map_err(js_err)?;
    }
    if let Some((content_type, text)) = body {
        headers.append("Content-Type", content_type).map_err(js_err)?;
        init.set_body(&JsValue::from_str(&text));
    }
    init.set_headers(&headers);
    let request = Request::new_with_str_and_init(url, &init).map_err(js_err)?;
    let window = web_sys::window().expect("a window");
    let response: Response = JsFuture::from(window.fetch_with_request(&request))
        .await
        .map_err(js_err)?
        .unchecked_into();
    let status = response.status();
    let text = JsFuture::from(response.text().map_err(js_err)?)
        .await
        .map_err(js_err)?
        .as_string()
        .unwrap_or_default();
    if response.ok() {
        return Ok((status, text));
    }
    Err(fail_of(status, &text))
}

/// The server's error body: `{"error": {"code", "message"}}` (see `docs/api.md`).
#[derive(serde::Deserialize)]
struct ErrorBody {
    error: ErrorDetail,
}

#[derive(serde::Deserialize)]
struct ErrorDetail {
    #[serde(default)]
    code: String,
    message: String,
}

/// The failure a refused request's `status` and body `text` describe (`HTTP {status}` when the
/// body is no error body).
pub fn fail_of(status: u16, text: &str) -> Fail {
    match serde_json::from_str::<ErrorBody>(text) {
        Ok(ErrorBody { error }) => Fail {
            status,
            message: error.message,
            code: error.code,
        },
        Err(_) => Fail::new(status, format!("HTTP {status}")),
    }
}

/// `GET url` decoded as JSON.
pub async fn get<T: DeserializeOwned>(url: &str, token: Option<&str>) -> Result<T, Fail> {
    let (_, text) = send("GET", url, token, None).await?;
    decode(&text)
}

/// The annotator's campaign (without its completion code, which only `GET /me` gives).
pub async fn campaign(me: &crate::store::Annotator) -> Result<scenerisk_core::wire::Campaign, Fail> {
    get(&format!("/api/v1/campaigns/{}", me.campaign_id), Some(&me.token)).await
}

/// `POST url` with a JSON body, decoded as JSON.
pub async fn post<T: DeserializeOwned>(
    url: &str,
    token: Option<&str>,
    body: &impl serde::Serialize,
) -> Result<T, Fail> {
    let body = serde_json::to_string(body).map_err(|e| Fail::new(0, format!("cannot write the request: {e}")))?;
    let (_, text) = send("POST", url, token, Some(("application/json", body))).await?;
    decode(&text)
}

/// Decodes a JSON body.
pub fn decode<T: DeserializeOwned>(text: &str) -> Result<T, Fail> {
    serde_json::from_str(text).map_err(|e| Fail::new(0, format!("unexpected response: {e}")))
}

/// `GET url` as raw bytes (model files, sample clips).
pub async fn bytes(url: &str) -> Result<Vec<u8>, Fail> {
    let window = web_sys::window().expect("a window");
    let response: Response = JsFuture::from(window.fetch_with_str(url))
        .await
        .map_err(js_err)?
        .unchecked_into();
    if !response.ok() {
        return Err(Fail::new(response.status(), format!("cannot load {url}")));
    }
    let buffer = JsFuture::from(response.array_buffer().map_err(js_err)?)
        .await
        .map_err(js_err)?;
    Ok(js_sys::Uint8Array::new(&buffer).to_vec())
}
