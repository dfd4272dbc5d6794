//! Krippendorff's α of a campaign the size the dashboard must handle: 3,000 clips rated 5 times
//! each by 1,500 annotators, overall and per annotator (`GET /campaigns/{id}/agreement`).

use criterion::{Criterion, criterion_group, criterion_main};
use scenerisk_core::agreement::{Level, Unit, rater_alphas, unit_alpha};

/// 3,000 units of 5 ratings in −2..=2 from 1,500 raters, from a fixed SplitMix64 stream.
fn campaign() -> Vec<Unit> {
    let mut state = 0x5eed_u64;
    let mut next = move || {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    };
    (0..3_000)
        .map(|u| {
            (0..5)
                .map(|k| ((u * 5 + k) % 1_500, (next() % 5) as f64 - 2.0))
                .collect()
        })
        .collect()
}

fn agreement(c: &mut Criterion) {
    let units = campaign();
    c.bench_function("agreement 3000 clips x 1500 annotators (alpha + every rater's)", |b| {
        b.iter(|| {
            let overall = unit_alpha(&units, Level::Interval);
            let ordinal = unit_alpha(&units, Level::Ordinal);
            let raters = rater_alphas(&units, 1_500, Level::Interval);
            (overall, ordinal, raters)
        });
    });
}

criterion_group!(benches, agreement);
criterion_main!(benches);
