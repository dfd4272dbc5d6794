//! The JSON the annotation server and its web app exchange, in one place both build against
//! (serde only, so it compiles for `wasm32-unknown-unknown`): ratings, answers, aggregates, the model's
//! predictions and the app's pages. `docs/api.md` documents the routes that carry them.

mod crowd;
mod page;
mod prediction;
mod rating;
mod report;

pub use crowd::{ConsentAnswer, JoinRequest, Me, PaymentRow, StudyState, Suggestion};
pub use page::Page;
pub use prediction::{FrameAttention, Prediction, clip_weights, top_vehicle};
pub use rating::{Answer, Phase, Rating, Submission};
pub use report::Aggregate;
pub use uuid::Uuid;
