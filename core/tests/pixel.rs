//! The pixel baseline learns: a small network trained on synthetic lane changes (a risky clip has
//! a car that closes to within about 2 m of the ego, a safe one none within 16 m) ranks fresh
//! clips far better than chance, and the same seed trains the same network.
#![cfg(feature = "train")]

#[path = "common/synthetic_clips.rs"]
mod synthetic;

use scenerisk_core::Clip;
use scenerisk_core::baseline::pixel::{PixelConfig, PixelData, train};
use scenerisk_core::metrics::Metrics;
use scenerisk_core::model::device;
use scenerisk_core::raster::RasterConfig;

/// A network and raster small enough to train in seconds in a debug build.
fn small() -> PixelConfig {
    PixelConfig::new()
        .with_frames(4)
        .with_raster(RasterConfig {
            width: 32,
            height: 16,
            half_length_m: 20.0,
            half_width_m: 8.0,
        })
        .with_channels([4, 8, 8])
        .with_features(16)
        .with_lstm_hidden(16)
        .with_batch_size(8)
        .with_lr(3e-3)
        .with_epochs(25)
        .with_patience(Some(6))
        .with_seed(3)
}

/// `count` synthetic clips from `seed` on, alternating safe and risky, of 10..=13 frames.
fn data(count: usize, seed: u64, config: &PixelConfig) -> PixelData {
    let clips: Vec<Clip> = (0..count)
        .map(|i| synthetic::clip(&format!("c{i}"), i % 2 == 1, 10 + i % 4, 2 + i % 3, seed + i as u64))
        .collect();
    let labels: Vec<u8> = (0..count).map(|i| (i % 2) as u8).collect();
    let refs: Vec<&Clip> = clips.iter().collect();
    PixelData::of(&refs, &labels, config)
}

#[test]
fn the_pixel_baseline_trains_and_beats_chance() {
    let config = small();
    let (fit, select, test) = (data(32, 100, &config), data(8, 500, &config), data(16, 900, &config));
    let trained = train(&config, &fit, Some(&select));
    assert!(
        (1..=config.epochs).contains(&trained.best_epoch),
        "{}",
        trained.best_epoch
    );
    let risks = trained.model.risks(&test, 8, &device::inference_device());
    let m = Metrics::of(&test.labels, &risks);
    assert!(m.auc >= 0.8, "test AUC {:.3}, accuracy {:.3}", m.auc, m.accuracy);
    assert!(
        m.accuracy > 0.6,
        "test accuracy {:.3}, epoch {}, risks {risks:?}",
        m.accuracy,
        trained.best_epoch
    );
    // Deterministic: the same seed, the same risks.
    let again = train(&config, &fit, Some(&select));
    assert_eq!(again.model.risks(&test, 8, &device::inference_device()), risks);
}
