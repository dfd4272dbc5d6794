//! The JSON the annotation server and its web app exchange, in one place both build against
//! (serde only, so it compiles for `wasm32-unknown-unknown`): ratings, aggregates and the model's
//! predictions. `server/API.md` documents the routes that carry them.

mod prediction;
mod rating;
mod report;

pub use prediction::{FrameAttention, Prediction, top_vehicle};
pub use rating::{Phase, Rating, Submission};
pub use report::Aggregate;
pub use uuid::Uuid;
