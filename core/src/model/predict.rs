//! The one prediction path: a model file's model and header, and a clip in, a [`Prediction`] out
//! (clip → scene graphs → tensors → forward pass → attention by node id). The CLI, the web app
//! and its WebGPU module all predict through a [`Predictor`]: `predict`, `predict_batch` and
//! `predict_async` give [`Prediction`]s, `explanations` the graphs and attention by node index
//! that `scenerisk explain` draws.

use burn::prelude::Device;

use super::Ensemble;
use super::explain::Explanation;
use super::file::{ModelFileError, ModelHeader, from_bytes};
use crate::clip::Clip;
use crate::graph::{GraphError, GraphTensors, SceneGraph};
use crate::wire::Prediction;

/// Why a clip could not be predicted.
#[derive(Debug, thiserror::Error)]
pub enum PredictError {
    /// The clip's scene graphs could not be built.
    #[error(transparent)]
    Graph(#[from] GraphError),
    /// The device could not hand the outputs back (WebGPU).
    #[error("{0}")]
    ReadBack(String),
}

/// A clip's scene graphs and the model's raw outputs for it.
pub struct Explained {
    /// One scene graph per frame, built with the model's graph settings.
    pub graphs: Vec<SceneGraph>,
    /// Risk, α, kept flags and β by node index.
    pub explanation: Explanation,
}

/// A loaded model with the header it was stored with, on the device it runs on.
pub struct Predictor {
    model: Ensemble,
    header: ModelHeader,
    device: Device,
}

impl Predictor {
    /// A predictor for `model` (with its file `header`) on `device`.
    pub fn new(model: Ensemble, header: ModelHeader, device: Device) -> Self {
        Self { model, header, device }
    }

    /// Loads a model file's bytes onto `device`.
    pub fn from_bytes(bytes: &[u8], device: Device) -> Result<Self, ModelFileError> {
        let (model, header) = from_bytes(bytes, &device)?;
        Ok(Self::new(model, header, device))
    }

    /// The model file's header (config, graph settings, metadata).
    pub fn header(&self) -> &ModelHeader {
        &self.header
    }

    /// The model.
    pub fn model(&self) -> &Ensemble {
        &self.model
    }

    /// The graphs and attention by node index of `clips`, in one forward pass.
    pub fn explanations(&self, clips: &[Clip]) -> Result<Vec<Explained>, GraphError> {
        let graphs: Vec<Vec<SceneGraph>> = clips
            .iter()
            .map(|c| SceneGraph::of_clip(c, &self.header.graph))
            .collect::<Result<_, _>>()?;
        let tensors: Vec<Vec<GraphTensors>> = graphs.iter().map(|g| frame_tensors(g)).collect();
        let refs: Vec<&[GraphTensors]> = tensors.iter().map(Vec::as_slice).collect();
        let explanations = self.model.explanations(&refs, &self.device);
        Ok(graphs
            .into_iter()
            .zip(explanations)
            .map(|(graphs, explanation)| Explained { graphs, explanation })
            .collect())
    }

    /// The predictions of `clips`, in one forward pass.
    pub fn predict_batch(&self, clips: &[Clip]) -> Result<Vec<Prediction>, GraphError> {
        Ok(clips
            .iter()
            .zip(self.explanations(clips)?)
            .map(|(clip, e)| e.explanation.prediction(clip, &e.graphs))
            .collect())
    }

    /// The prediction of one clip.
    pub fn predict(&self, clip: &Clip) -> Result<Prediction, GraphError> {
        let mut one = self.predict_batch(std::slice::from_ref(clip))?;
        Ok(one.pop().expect("one prediction per clip"))
    }

    /// [`Self::predict`] reading the outputs back without blocking, as WebGPU in a browser needs.
    pub async fn predict_async(&self, clip: &Clip) -> Result<Prediction, PredictError> {
        let graphs = SceneGraph::of_clip(clip, &self.header.graph)?;
        let mut one = self
            .model
            .explanations_async(&[frame_tensors(&graphs).as_slice()], &self.device)
            .await
            .map_err(PredictError::ReadBack)?;
        let explanation = one.pop().expect("one explanation per clip");
        Ok(explanation.prediction(clip, &graphs))
    }
}

/// The tensors of a clip's frame graphs.
fn frame_tensors(graphs: &[SceneGraph]) -> Vec<GraphTensors> {
    graphs.iter().map(SceneGraph::tensors).collect()
}
