//! Simulation speed: the whole 1043-syn preset (1043 clips after class quotas) from one seed.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use scenerisk_core::sim::{SimConfig, simulate};

fn bench(c: &mut Criterion) {
    let config = SimConfig::preset("1043-syn").expect("preset exists");
    let mut group = c.benchmark_group("simulate_1043");
    group.sample_size(10).measurement_time(Duration::from_secs(30));
    group.bench_function("1043-syn", |b| {
        b.iter(|| simulate(black_box(&config), black_box(7)).expect("quotas fill"))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
