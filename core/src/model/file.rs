//! Model files: a magic line, a JSON header (format version, model config, vocabularies, graph
//! config, free-form metadata), then burn's burnpack record of the parameters.

use burn::module::{Module, Param, ParamId};
use burn::nn::Linear;
use burn::prelude::*;
use burn::store::ModuleRecord;
use serde::{Deserialize, Serialize};

use super::dropout::Dropout;
use super::edge::EdgeLayer;
use super::mrgcn::MrGcnLayer;
use super::pool::Pool;
use super::temporal::TemporalModel;
use super::trees::KinematicTrees;
use super::{Ensemble, EnsembleConfig, ModelConfig, RiskModel, device};
use crate::config::GraphConfig;
use crate::vocab::{NodeType, Relation};

/// First line of every model file.
pub const MAGIC: &[u8] = b"SCENERISK-MODEL\n";
/// Version of the file layout and of the model's parameter layout.
pub const FORMAT_VERSION: u32 = 1;

/// Model options added within format version 1; a file written before one existed gets the
/// option's default (its behaviour at the time).
const ADDED_OPTIONS: &[&str] = &[
    "kinematic",
    "aggregation",
    "attributes",
    "conv",
    "clip_summary",
    "summary_dropout",
    "members",
    "rescale_shown_summary",
    "summary_trees",
    "calibration_scale",
    "calibration_shift",
];

/// Adds the [`ADDED_OPTIONS`] a header's model config lacks, with their default values, and the
/// relation count, which files from before it was an option take from their relation vocabulary.
fn fill_added_options(header: &mut serde_json::Value) {
    let defaults = serde_json::to_value(EnsembleConfig::single(ModelConfig::new())).unwrap_or_default();
    let relations = header.get("relations").and_then(|r| r.as_array()).map(Vec::len);
    let Some(model) = header.get_mut("model").and_then(|m| m.as_object_mut()) else {
        return;
    };
    for &key in ADDED_OPTIONS {
        if let Some(value) = defaults.get(key) {
            model.entry(key).or_insert_with(|| value.clone());
        }
    }
    if let Some(count) = relations {
        model.entry("relations").or_insert_with(|| count.into());
    }
}

/// The JSON header of a model file.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ModelHeader {
    /// [`FORMAT_VERSION`] of the writer.
    pub format_version: u32,
    /// The model's shape: its networks' hyper-parameters, members, trees and calibration.
    pub model: EnsembleConfig,
    /// The node-type names in one-hot order.
    pub node_types: Vec<String>,
    /// The relation names in id order.
    pub relations: Vec<String>,
    /// The scene-graph extraction settings the model was trained with.
    pub graph: GraphConfig,
    /// Anything else worth keeping (training summary, seed ...).
    #[serde(default)]
    pub metadata: serde_json::Value,
}

/// Why a model file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ModelFileError {
    /// Not a SceneRisk model file.
    #[error("not a SceneRisk model file (bad magic)")]
    Magic,
    /// Written by an incompatible version.
    #[error("model file format version {found}, this build reads version {FORMAT_VERSION}")]
    Version {
        /// Version in the file.
        found: u32,
    },
    /// The vocabularies differ from this build's.
    #[error("model file {what} vocabulary {found:?} differs from this build's {expected:?}")]
    Vocabulary {
        /// `node type` or `relation`.
        what: &'static str,
        /// In the file.
        found: Vec<String>,
        /// In this build.
        expected: Vec<String>,
    },
    /// The header or the record is malformed or does not match the config.
    #[error("model file is corrupt or does not match its config: {0}")]
    Corrupt(String),
}

/// This build's node-type names in one-hot order.
fn node_type_names() -> Vec<String> {
    NodeType::ALL.iter().map(|t| t.name().to_owned()).collect()
}

/// This build's relation names in id order.
fn relation_names() -> Vec<String> {
    Relation::ALL.iter().map(|r| r.name().to_owned()).collect()
}

impl ModelHeader {
    /// A header for `model` with this build's vocabularies (the first `model.network.relations`
    /// relations).
    pub fn new(model: EnsembleConfig, graph: GraphConfig, metadata: serde_json::Value) -> Self {
        let known_relations = model.network.relations;
        Self {
            format_version: FORMAT_VERSION,
            model,
            node_types: node_type_names(),
            relations: relation_names().into_iter().take(known_relations).collect(),
            graph,
            metadata,
        }
    }

    /// Errors if the version or the vocabularies differ from this build's.
    fn check(&self) -> Result<(), ModelFileError> {
        if self.format_version != FORMAT_VERSION {
            return Err(ModelFileError::Version {
                found: self.format_version,
            });
        }
        let (node_types, all_relations) = (node_type_names(), relation_names());
        let mismatch = |what, found: &Vec<String>, expected| ModelFileError::Vocabulary {
            what,
            found: found.clone(),
            expected,
        };
        if self.node_types != node_types {
            return Err(mismatch("node type", &self.node_types, node_types));
        }
        // Relations are only ever appended: a file may know the first `model.relations` of them.
        let known = self.relations.len() == self.model.network.relations && all_relations.starts_with(&self.relations);
        if !known {
            return Err(mismatch("relation", &self.relations, all_relations));
        }
        Ok(())
    }
}

/// The parameters as format version 1 lays them out: the first member's network at the root
/// (the fields of [`RiskModel`], in its order), the other members under `members`, the trees
/// under `trees`. A record's keys are these paths and its ids their order, so this layout is the
/// file's.
#[derive(Module, Debug)]
struct StoredParams {
    layers: Vec<MrGcnLayer>,
    edge_layers: Vec<EdgeLayer>,
    node_mlp: Option<Linear>,
    pool: Pool,
    temporal: TemporalModel,
    head: Linear,
    out: Linear,
    members: Vec<RiskModel>,
    trees: Option<KinematicTrees>,
}

impl From<Ensemble> for StoredParams {
    fn from(ensemble: Ensemble) -> Self {
        let mut members = ensemble.members.into_iter();
        let first = members.next().expect("an ensemble has at least one member");
        Self {
            layers: first.layers,
            edge_layers: first.edge_layers,
            node_mlp: first.node_mlp,
            pool: first.pool,
            temporal: first.temporal,
            head: first.head,
            out: first.out,
            members: members.collect(),
            trees: ensemble.trees,
        }
    }
}

impl StoredParams {
    /// The ensemble of `config` these parameters belong to.
    fn into_ensemble(self, config: &EnsembleConfig) -> Ensemble {
        let first = RiskModel {
            layers: self.layers,
            edge_layers: self.edge_layers,
            node_mlp: self.node_mlp,
            pool: self.pool,
            temporal: self.temporal,
            head: self.head,
            out: self.out,
            dropout: Dropout::new(config.network.dropout),
            config: config.network.clone(),
        };
        Ensemble {
            members: std::iter::once(first).chain(self.members).collect(),
            trees: self.trees,
            calibration: config.calibration,
        }
    }
}

/// Serialises `model` with `header` into the bytes of a model file.
pub fn to_bytes(model: &Ensemble, header: &ModelHeader) -> Result<Vec<u8>, ModelFileError> {
    let json = serde_json::to_vec(header).map_err(|e| ModelFileError::Corrupt(e.to_string()))?;
    let record = StoredParams::from(model.clone())
        .map(&mut NumberParams(0))
        .into_record()
        .into_bytes()
        .map_err(|e| ModelFileError::Corrupt(e.to_string()))?;
    let mut out = MAGIC.to_vec();
    out.extend_from_slice(&(json.len() as u64).to_le_bytes());
    out.extend_from_slice(&json);
    out.extend_from_slice(&record);
    Ok(out)
}

/// Gives the parameters the ids 0, 1, 2, … in module order. burn draws a random id for every new
/// parameter and stores it in the record; numbering them makes a model file a function of the
/// weights alone, so the same training command writes the same bytes.
struct NumberParams(u64);

impl burn::module::ModuleMapper for NumberParams {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let (_, value, mapper) = param.consume();
        self.0 += 1;
        Param::from_mapped_value(ParamId::from(self.0 - 1), value, mapper)
    }
}

/// Reads a model file's bytes onto `device`: the model (in inference mode) and its header.
pub fn from_bytes(bytes: &[u8], device: &Device) -> Result<(Ensemble, ModelHeader), ModelFileError> {
    let rest = bytes.strip_prefix(MAGIC).ok_or(ModelFileError::Magic)?;
    let corrupt = |e: &dyn std::fmt::Display| ModelFileError::Corrupt(e.to_string());
    let (len, rest) = rest
        .split_first_chunk::<8>()
        .ok_or_else(|| corrupt(&"truncated header"))?;
    let len = usize::try_from(u64::from_le_bytes(*len)).map_err(|e| corrupt(&e))?;
    if rest.len() < len {
        return Err(corrupt(&"truncated header"));
    }
    let (json, record) = rest.split_at(len);
    let mut version: serde_json::Value = serde_json::from_slice(json).map_err(|e| corrupt(&e))?;
    let found = version.get("format_version").and_then(|v| v.as_u64());
    if let Some(found) = found.filter(|&f| f != u64::from(FORMAT_VERSION)) {
        return Err(ModelFileError::Version { found: found as u32 });
    }
    fill_added_options(&mut version);
    let header: ModelHeader = serde_json::from_value(version).map_err(|e| corrupt(&e))?;
    header.check()?;
    header.model.validate().map_err(|e| corrupt(&e))?;
    let record =
        ModuleRecord::from_bytes(burn::tensor::Bytes::from_bytes_vec(record.to_vec())).map_err(|e| corrupt(&e))?;
    // The file's weights replace the initial ones; holding the RNG keeps their draws out of the
    // stream of a training on another thread.
    let params = StoredParams::from(header.model.init(&device::held(device.clone())))
        .try_load_record(record)
        .map_err(|e| corrupt(&e))?;
    let model = params.into_ensemble(&header.model);
    let model = Ensemble {
        members: model
            .members
            .into_iter()
            .map(|m| m.with_all_relations().valid())
            .collect(),
        trees: model.trees.map(|t| t.valid()),
        ..model
    };
    Ok((model, header))
}
