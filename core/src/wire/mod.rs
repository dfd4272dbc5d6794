//! The JSON the annotation server and its web app exchange, in one place both build against
//! (serde only, so it compiles for `wasm32-unknown-unknown`): campaigns and invites, joins, the
//! next clip, ratings, answers, imports, reports, the model's predictions and the app's pages.
//! `docs/api.md` documents the routes that carry them.

mod campaign;
mod crowd;
mod import;
mod next;
mod page;
mod prediction;
mod rating;
mod report;

pub use campaign::{Campaign, CreatedInvite, Invite, InviteCheck, InviteCheckRequest};
pub use crowd::{AdminMe, ConsentAnswer, JoinRequest, Joined, Me, PaymentRow, StudyState, Suggestion};
pub use import::{ImportMode, ImportReport, LineError};
pub use next::{Next, NextClip, NothingLeft};
pub use page::Page;
pub use prediction::{FrameAttention, Prediction, clip_weights, top_vehicle};
pub use rating::{Answer, Phase, Rating, Submission};
pub use report::{Aggregate, Agreement, AnnotatorReport, RaterAlpha};
pub use uuid::Uuid;
