//! SceneRisk core: the clip format, scene-graph extraction, the lane-change simulator, the risk
//! model and label statistics. No I/O beyond parsing: compiles natively and to
//! `wasm32-unknown-unknown`.

pub mod agreement;
pub mod baseline;
pub mod clip;
pub mod config;
pub mod consensus;
pub mod graph;
pub mod image;
pub mod import;
pub mod kinematics;
pub mod labels;
pub mod parse;
pub mod raster;
pub mod render;
pub mod sim;
pub mod stats;
pub mod validate;
pub mod vocab;
pub mod wire;

pub use clip::{Clip, Frame, FrameImage, Lane, Object, ObjectClass};
pub use config::{DistanceThresholds, GraphConfig, LaneMode, PairMode};
pub use graph::{GraphTensors, SceneGraph};
pub use parse::{ClipError, ClipReader, ReadError, parse_clip_line, parse_clips};
pub use vocab::{NodeType, Relation};
pub mod metrics;
#[cfg(feature = "model")]
pub mod model;
pub mod split;
