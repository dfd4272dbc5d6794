//! Dropout whose mask is drawn on the host.
//!
//! burn 0.22's `nn::Dropout` draws its mask through a generic per-element sampler
//! (`Tensor::random_like` with a Bernoulli distribution); at batch 16 that took 15–16 % of a
//! training step. This one draws the whole mask from one ChaCha8 stream (the `chacha20` crate,
//! which picks AVX2 at run time), seeded by a single draw from the device's RNG, so a seeded
//! device still gives the same masks run after run.
//! Inside [`with_seeds`] the seeds come from a stream of this thread instead, so that the shards
//! of a batch, trained on threads of their own, draw their masks in no race for the device's RNG.

use std::cell::RefCell;

use burn::prelude::*;
use burn::tensor::Distribution;
use chacha20::ChaCha8Rng;
use rand::{Rng, SeedableRng};

thread_local! {
    /// The mask seeds of this thread while inside [`with_seeds`].
    static SEEDS: RefCell<Option<ChaCha8Rng>> = const { RefCell::new(None) };
}

/// Runs `f` with every dropout mask on this thread seeded from the ChaCha8 stream of `seed`
/// rather than from the device's RNG.
pub fn with_seeds<T>(seed: u64, f: impl FnOnce() -> T) -> T {
    /// Clears the stream when `f` returns or panics.
    struct Reset;
    impl Drop for Reset {
        fn drop(&mut self) {
            SEEDS.with(|s| s.borrow_mut().take());
        }
    }
    SEEDS.with(|s| *s.borrow_mut() = Some(ChaCha8Rng::seed_from_u64(seed)));
    let _reset = Reset;
    f()
}

/// Zeroes each element with probability `prob` and scales the kept ones by `1 / (1 - prob)`;
/// active only on an autodiff device (training), the identity otherwise.
#[derive(Module, Debug)]
pub struct Dropout {
    /// Probability of zeroing an element, in `[0, 1)`.
    pub prob: f64,
}

impl Dropout {
    /// Dropout with probability `prob`, which must lie in `[0, 1)`.
    pub fn new(prob: f64) -> Self {
        assert!(
            (0.0..1.0).contains(&prob),
            "dropout probability {prob} is not in [0, 1)"
        );
        Self { prob }
    }

    /// Applies dropout to `x` when training.
    pub fn forward<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        let device = x.device();
        if self.prob == 0.0 || !device.is_autodiff() {
            return x;
        }
        let shape = x.shape();
        let seed = SEEDS.with(|s| s.borrow_mut().as_mut().map(Rng::next_u64));
        let seed = seed.unwrap_or_else(|| draw_seed(&device));
        let mask = scaled_mask(shape.num_elements(), 1.0 - self.prob, seed);
        x * Tensor::from_data(TensorData::new(mask, shape), &device)
    }
}

/// A 60-bit seed from two 30-bit draws of the device's RNG (the CPU backend's integers are 32-bit).
pub fn draw_seed(device: &Device) -> u64 {
    let halves = Tensor::<1, Int>::random([2], Distribution::Uniform(0.0, f64::from(1u32 << 30)), device);
    let halves = halves
        .into_data()
        .convert::<i64>()
        .try_to_vec::<i64>()
        .expect("an integer tensor converts to i64");
    halves.iter().fold(0, |seed, &half| (seed << 30) | half as u64)
}

/// `len` mask values from the ChaCha8 stream of `seed`: `1 / keep` with probability `keep`, else 0.
fn scaled_mask(len: usize, keep: f64, seed: u64) -> Vec<f32> {
    // A uniform `u32` lies below `keep * 2^32` with probability `keep` (to within 2^-32). That
    // rounds to at most 2^32, below which every word lies.
    let scale = (1.0 / keep) as f32;
    let Ok(threshold) = u32::try_from((keep * 4_294_967_296.0) as u64) else {
        return vec![scale; len];
    };
    let mut stream = vec![0u8; 4 * len];
    // The stream's bytes in one call: the words `next_u32` would give, in little-endian order.
    ChaCha8Rng::seed_from_u64(seed).fill_bytes(&mut stream);
    // One comparison of `u32`s per value, so the loop vectorises.
    let (words, _) = stream.as_chunks::<4>();
    words
        .iter()
        .map(|&word| {
            if u32::from_le_bytes(word) < threshold {
                scale
            } else {
                0.0
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::device;

    /// About `keep` of the mask is kept, each kept value is `1 / keep`, and a seed gives one mask.
    #[test]
    fn the_mask_keeps_the_asked_fraction() {
        let mask = scaled_mask(100_000, 0.9, 7);
        let kept = mask.iter().filter(|&&m| m != 0.0).count();
        assert!((89_400..=90_600).contains(&kept), "kept {kept} of 100000");
        assert!(mask.iter().all(|&m| m == 0.0 || (m - 1.0 / 0.9).abs() < 1e-6));
        assert_eq!(mask, scaled_mask(100_000, 0.9, 7));
        assert_ne!(mask, scaled_mask(100_000, 0.9, 8));
        // A keep probability that rounds to 1 keeps every value.
        assert_eq!(scaled_mask(5, 1.0, 3), vec![1.0; 5]);
    }

    /// The bulk draw gives the masks that drawing one word at a time gave (so models trained
    /// before it came in train the same), also for lengths that end inside a ChaCha block.
    #[test]
    fn the_mask_is_the_word_by_word_stream() {
        for len in [1, 15, 16, 17, 1000, 1601] {
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let threshold = (0.9 * 4_294_967_296.0) as u64;
            let scale = (1.0 / 0.9_f64) as f32;
            let one_by_one: Vec<f32> = (0..len)
                .map(|_| {
                    if u64::from(rng.next_u32()) < threshold {
                        scale
                    } else {
                        0.0
                    }
                })
                .collect();
            assert_eq!(scaled_mask(len, 0.9, 5), one_by_one, "length {len}");
        }
    }

    /// chacha20's ChaCha8, which draws the masks and the simulator's numbers, gives every word,
    /// `u64` and byte of rand_chacha's, which drew them before: the same seeds still give the
    /// same masks and the same simulated clips.
    #[test]
    fn chacha20_gives_rand_chachas_stream() {
        for seed in [0, 1, 5, 77, u64::MAX] {
            for len in [1, 3, 63, 64, 65, 257, 4093, 100_000] {
                let (mut old, mut new) = (vec![0u8; len], vec![0u8; len]);
                rand_chacha::ChaCha8Rng::seed_from_u64(seed).fill_bytes(&mut old);
                ChaCha8Rng::seed_from_u64(seed).fill_bytes(&mut new);
                assert_eq!(old, new, "seed {seed}, {len} bytes");
            }
            let (mut old, mut new) = (
                rand_chacha::ChaCha8Rng::seed_from_u64(seed),
                ChaCha8Rng::seed_from_u64(seed),
            );
            for i in 0..1000 {
                let (mut a, mut b) = ([0u8; 7], [0u8; 7]);
                match i % 3 {
                    0 => assert_eq!(old.next_u32(), new.next_u32(), "seed {seed}, draw {i}"),
                    1 => assert_eq!(old.next_u64(), new.next_u64(), "seed {seed}, draw {i}"),
                    _ => {
                        old.fill_bytes(&mut a);
                        new.fill_bytes(&mut b);
                        assert_eq!(a, b, "seed {seed}, draw {i}");
                    }
                }
            }
        }
    }

    /// Inference leaves the input alone.
    #[test]
    fn inference_is_the_identity() {
        let device = device::inference_device();
        let x = Tensor::<2>::ones([4, 5], &device);
        let y = Dropout::new(0.5).forward(x.clone());
        assert_eq!(y.into_data(), x.into_data());
    }

    /// On the training device the mask zeroes some elements, scales the rest, and repeats
    /// itself after reseeding the device.
    #[cfg(feature = "train")]
    #[test]
    fn training_drops_and_rescales_reproducibly() {
        let draw = |seed| {
            let device = device::seeded(device::training_device(), seed);
            let x = Tensor::<2>::ones([50, 40], &*device);
            Dropout::new(0.25)
                .forward(x)
                .into_data()
                .try_to_vec::<f32>()
                .expect("floats")
        };
        let first = draw(3);
        let dropped = first.iter().filter(|&&v| v == 0.0).count();
        assert!((350..=650).contains(&dropped), "dropped {dropped} of 2000");
        assert!(first.iter().all(|&v| v == 0.0 || (v - 1.0 / 0.75).abs() < 1e-6));
        assert_eq!(first, draw(3));
        assert_ne!(first, draw(4));
    }
}
