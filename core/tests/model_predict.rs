//! The one prediction path: a `Predictor` over the shipped default model gives every sample clip
//! the model's own risk and attention, alone or in a batch, and its JSON line reads back as itself.
#![cfg(feature = "model")]

mod common;

use scenerisk_core::model::device;
use scenerisk_core::model::predict::Predictor;
use scenerisk_core::parse_clips;
use scenerisk_core::wire::Prediction;

#[test]
fn predictions_carry_the_models_risk_and_one_attention_row_per_frame() {
    let predictor = Predictor::from_bytes(common::DEFAULT_MODEL, device::inference_device()).unwrap();
    let clips = parse_clips("sample.jsonl", common::SAMPLE).unwrap();
    let batch = predictor.predict_batch(&clips).unwrap();
    let risks = common::sample_risks();
    assert_eq!(batch.len(), clips.len());
    for ((clip, p), risk) in clips.iter().zip(&batch).zip(risks) {
        assert_eq!(p.clip_id.as_deref(), Some(clip.clip_id.as_str()));
        assert_eq!(p.label, clip.label);
        assert_eq!(p.risk, f64::from(risk), "{}", clip.clip_id);
        let frames: Vec<usize> = p.frames.iter().map(|f| f.frame).collect();
        assert_eq!(frames, (0..clip.frames.len()).collect::<Vec<_>>());
        assert!(p.has_attention());
        for f in &p.frames {
            assert!(f.kept.iter().all(|id| f.alpha.contains_key(id)), "kept nodes have an α");
        }
    }
}

#[test]
fn one_clip_alone_is_predicted_as_in_a_batch_and_its_line_reads_back() {
    let predictor = Predictor::from_bytes(common::DEFAULT_MODEL, device::inference_device()).unwrap();
    let clips = parse_clips("sample.jsonl", common::SAMPLE).unwrap();
    let batch = predictor.predict_batch(&clips).unwrap();
    for (clip, in_batch) in clips.iter().zip(&batch) {
        let alone = predictor.predict(clip).unwrap();
        assert_eq!(&alone, in_batch, "{}", clip.clip_id);
        let line = alone.to_json_line();
        let read: Prediction = serde_json::from_str(&line).unwrap();
        assert_eq!(read, alone);
        assert_eq!(read.to_json_line(), line);
    }
}
