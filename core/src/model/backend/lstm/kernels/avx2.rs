//! The cell update's loop on x86-64 with AVX2, chosen at run time. `wide` (1.8) picks its
//! instructions when compiling, so in a baseline x86-64 build its `f32x8` is two SSE2 halves and
//! its `exp`, `exp_m1` and `tanh` take about 20 % of a batch-1 forward pass. Here they are ported
//! operation for operation to 256-bit registers: the same constants, the same order, no fused
//! multiply-adds and the same early exits, so every value rounds as wide's does and the results
//! are wide's bit for bit (the tests check this over a sweep of inputs). Whether the CPU has
//! AVX2 therefore changes no value, in inference or in training.

use std::arch::x86_64::{
    __m256, __m256i, _CMP_EQ_OQ, _CMP_GE_OQ, _CMP_GT_OQ, _CMP_LT_OQ, _CMP_UNORD_Q, _mm256_add_ps, _mm256_and_ps,
    _mm256_and_si256, _mm256_andnot_ps, _mm256_blendv_ps, _mm256_castps_si256, _mm256_castsi256_ps, _mm256_cmp_ps,
    _mm256_cmpeq_epi32, _mm256_cvtepi32_ps, _mm256_cvtps_epi32, _mm256_cvttps_epi32, _mm256_div_ps, _mm256_loadu_ps,
    _mm256_movemask_ps, _mm256_mul_ps, _mm256_set1_epi32, _mm256_set1_ps, _mm256_setzero_ps, _mm256_slli_epi32,
    _mm256_sllv_epi32, _mm256_srai_epi32, _mm256_storeu_ps, _mm256_sub_ps, _mm256_xor_ps, _mm256_xor_si256,
};

use super::{CellRows, LANES, lanes};

/// Whether this CPU runs [`forward`].
pub fn available() -> bool {
    std::is_x86_feature_detected!("avx2")
}

/// [`super::forward`]'s loop into `rows` (zeroed, with a tape to fill if it is not empty).
#[target_feature(enable = "avx2")]
pub fn forward(gx: &[f32], gh: &[f32], c: &[f32], [b, d]: [usize; 2], rows: &mut CellRows) {
    let taped = !rows.tape.is_empty();
    for row in 0..b {
        for lanes in lanes(d) {
            let gate = |k: usize| lanes.at(row * 4 * d + k * d);
            let i = sigmoid(sum(&gx[gate(0)], &gh[gate(0)]));
            let f = sigmoid(sum(&gx[gate(1)], &gh[gate(1)]));
            let o = sigmoid(sum(&gx[gate(2)], &gh[gate(2)]));
            let g = tanh(sum(&gx[gate(3)], &gh[gate(3)]));
            let cell = _mm256_add_ps(_mm256_mul_ps(f, load(&c[lanes.at(row * d)])), _mm256_mul_ps(i, g));
            let tanh_cell = tanh(cell);
            store(_mm256_mul_ps(o, tanh_cell), &mut rows.joint[lanes.at(row * 2 * d)]);
            store(cell, &mut rows.joint[lanes.at(row * 2 * d + d)]);
            if taped {
                for (k, value) in [i, f, o, g, tanh_cell].into_iter().enumerate() {
                    store(value, &mut rows.tape[lanes.at(row * 5 * d + k * d)]);
                }
            }
        }
    }
}

/// `a + b` of up to [`LANES`] values each.
#[target_feature(enable = "avx2")]
fn sum(a: &[f32], b: &[f32]) -> __m256 {
    _mm256_add_ps(load(a), load(b))
}

/// Up to [`LANES`] values, zero-padded (as wide's loop pads them).
#[target_feature(enable = "avx2")]
fn load(values: &[f32]) -> __m256 {
    if let Ok(full) = <&[f32; LANES]>::try_from(values) {
        // SAFETY: `full` holds the eight values that an unaligned load reads.
        return unsafe { _mm256_loadu_ps(full.as_ptr()) };
    }
    let mut lanes = [0.0; LANES];
    lanes[..values.len()].copy_from_slice(values);
    // SAFETY: as above, for `lanes`.
    unsafe { _mm256_loadu_ps(lanes.as_ptr()) }
}

/// The first `out.len()` lanes of `v`.
#[target_feature(enable = "avx2")]
fn store(v: __m256, out: &mut [f32]) {
    if let Ok(full) = <&mut [f32; LANES]>::try_from(&mut *out) {
        // SAFETY: `full` holds the eight values that an unaligned store writes.
        unsafe { _mm256_storeu_ps(full.as_mut_ptr(), v) };
        return;
    }
    let mut lanes = [0.0; LANES];
    // SAFETY: as above, for `lanes`.
    unsafe { _mm256_storeu_ps(lanes.as_mut_ptr(), v) };
    out.copy_from_slice(&lanes[..out.len()]);
}

/// The logistic function as the portable loop computes it: `1 / (1 + exp(-x))`.
#[target_feature(enable = "avx2")]
pub fn sigmoid(x: __m256) -> __m256 {
    let one = _mm256_set1_ps(1.0);
    _mm256_div_ps(one, _mm256_add_ps(one, exp(neg(x))))
}

/// wide's `f32x8::tanh`.
#[target_feature(enable = "avx2")]
pub fn tanh(x: __m256) -> __m256 {
    let a = abs(x);
    let large = _mm256_cmp_ps::<_CMP_GT_OQ>(a, _mm256_set1_ps(9.011));
    let signed_one = flipsign(_mm256_set1_ps(1.0), x);
    if all(large) {
        return signed_one;
    }
    let small = _mm256_cmp_ps::<_CMP_LT_OQ>(a, _mm256_set1_ps(2e-4));
    let t = exp_m1(_mm256_mul_ps(_mm256_set1_ps(-2.0), a));
    let pos = _mm256_div_ps(neg(t), _mm256_add_ps(t, _mm256_set1_ps(2.0)));
    let result = select(small, x, flipsign(pos, x));
    select(large, signed_one, result)
}

/// wide's `f32x8::exp`.
#[target_feature(enable = "avx2")]
pub fn exp(x: __m256) -> __m256 {
    let finite = is_finite(x);
    let neg_underflow = _mm256_and_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(x, _mm256_set1_ps(-103.63)), finite);
    if all(neg_underflow) {
        return _mm256_setzero_ps();
    }
    let Reduced { exp, .. } = reduced(x);
    let nan = is_nan(x);
    let mut result = select(nan, nan_pow(), exp);
    let pos_overflow = _mm256_and_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(x, _mm256_set1_ps(88.723)), finite);
    result = select(pos_overflow, infinity(), result);
    result = select(neg_underflow, _mm256_setzero_ps(), result);
    let (pos_inf, neg_inf) = infinities(x, finite, nan);
    result = select(pos_inf, infinity(), result);
    select(neg_inf, _mm256_setzero_ps(), result)
}

/// wide's `f32x8::exp_m1`.
#[target_feature(enable = "avx2")]
pub fn exp_m1(x: __m256) -> __m256 {
    let minus_one = _mm256_set1_ps(-1.0);
    if all(_mm256_cmp_ps::<_CMP_LT_OQ>(x, _mm256_set1_ps(-17.329))) {
        return minus_one;
    }
    let Reduced { exp_m1_reduced, exp, r } = reduced(x);
    let r_is_zero = _mm256_cmp_ps::<_CMP_EQ_OQ>(r, _mm256_setzero_ps());
    let z = select(r_is_zero, exp_m1_reduced, _mm256_sub_ps(exp, _mm256_set1_ps(1.0)));
    let (nan, finite) = (is_nan(x), is_finite(x));
    let mut result = select(nan, nan_pow(), z);
    let pos_overflow = _mm256_and_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(x, _mm256_set1_ps(88.723)), finite);
    result = select(pos_overflow, infinity(), result);
    let neg_underflow = _mm256_and_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(x, _mm256_set1_ps(-103.63)), finite);
    result = select(neg_underflow, minus_one, result);
    let (pos_inf, neg_inf) = infinities(x, finite, nan);
    result = select(pos_inf, infinity(), result);
    result = select(neg_inf, minus_one, result);
    select(_mm256_cmp_ps::<_CMP_EQ_OQ>(x, _mm256_setzero_ps()), x, result)
}

/// The shared middle of wide's `exp` and `exp_m1` (see [`reduced`]).
struct Reduced {
    /// `exp(x') - 1` by the polynomial, for `x = r·ln 2 + x'`.
    exp_m1_reduced: __m256,
    /// `exp(x)` before the special cases: `(1 + exp_m1_reduced)·2^r`, with `2^r` split at 127
    /// against overflow.
    exp: __m256,
    /// The nearest integer to `x·log2 e`.
    r: __m256,
}

/// wide's range reduction, polynomial and scaling, in its order.
#[target_feature(enable = "avx2")]
fn reduced(x: __m256) -> Reduced {
    let max_r = _mm256_set1_ps(127.0);
    let r = round_ties_even(_mm256_mul_ps(x, _mm256_set1_ps(std::f32::consts::LOG2_E)));
    let big = _mm256_cmp_ps::<_CMP_GT_OQ>(r, max_r);
    let r_safe = select(big, max_r, r);
    let excess = select(big, _mm256_sub_ps(r, max_r), _mm256_setzero_ps());
    let scale = pow2n(excess);
    let x = _mm256_sub_ps(x, _mm256_mul_ps(r, _mm256_set1_ps(0.693_359_4)));
    let x = _mm256_sub_ps(x, _mm256_mul_ps(r, _mm256_set1_ps(-2.121_944_4e-4)));
    let z = polynomial_5(
        x,
        [1.0 / 2.0, 1.0 / 6.0, 1.0 / 24.0, 1.0 / 120.0, 1.0 / 720.0, 1.0 / 5040.0],
    );
    let z = mul_add(z, _mm256_mul_ps(x, x), x);
    let exp = _mm256_mul_ps(
        _mm256_mul_ps(_mm256_add_ps(z, _mm256_set1_ps(1.0)), scale),
        pow2n(r_safe),
    );
    Reduced {
        exp_m1_reduced: z,
        exp,
        r,
    }
}

/// wide's `polynomial_5!`: `c0 + c1·x + … + c5·x⁵` in its (Estrin-like) order.
#[target_feature(enable = "avx2")]
fn polynomial_5(x: __m256, c: [f32; 6]) -> __m256 {
    let x2 = _mm256_mul_ps(x, x);
    let x4 = _mm256_mul_ps(x2, x2);
    let c = c.map(|value| _mm256_set1_ps(value));
    let high = mul_add(mul_add(c[5], x, c[4]), x4, mul_add(c[1], x, c[0]));
    mul_add(mul_add(c[3], x, c[2]), x2, high)
}

/// `2^n` for integral `n` as wide's `vm_pow2n` builds it, subnormal results included.
#[target_feature(enable = "avx2")]
fn pow2n(n: __m256) -> __m256 {
    let a = _mm256_add_ps(n, _mm256_add_ps(_mm256_set1_ps(127.0), _mm256_set1_ps(8_388_608.0)));
    let normal = _mm256_castsi256_ps(_mm256_slli_epi32::<23>(_mm256_castps_si256(a)));
    let subnormal = _mm256_cmp_ps::<_CMP_LT_OQ>(n, _mm256_set1_ps(-126.0));
    if !any(subnormal) {
        return normal;
    }
    let valid = _mm256_cmp_ps::<_CMP_GE_OQ>(n, _mm256_set1_ps(-149.0));
    let shift = _mm256_and_si256(
        trunc_int(_mm256_add_ps(n, _mm256_set1_ps(149.0))),
        _mm256_castps_si256(valid),
    );
    let mantissa = _mm256_castsi256_ps(_mm256_sllv_epi32(_mm256_set1_epi32(1), shift));
    select(subnormal, _mm256_and_ps(mantissa, valid), normal)
}

/// wide's SSE2 `round_ties_even`: the conversion to `i32` under the default rounding mode, and
/// `x` itself where that overflows.
#[target_feature(enable = "avx2")]
fn round_ties_even(x: __m256) -> __m256 {
    let int = _mm256_cvtps_epi32(x);
    let overflow = _mm256_castsi256_ps(_mm256_cmpeq_epi32(int, _mm256_set1_epi32(i32::MIN)));
    select(overflow, x, _mm256_cvtepi32_ps(int))
}

/// wide's SSE2 `trunc_int`: truncation, NaN as 0 and `i32::MAX` from 2³¹ up.
#[target_feature(enable = "avx2")]
fn trunc_int(x: __m256) -> __m256i {
    let non_nan = _mm256_and_ps(x, _mm256_cmp_ps::<_CMP_EQ_OQ>(x, x));
    let flip = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_GE_OQ>(x, _mm256_set1_ps(2_147_483_648.0)));
    _mm256_xor_si256(flip, _mm256_cvttps_epi32(non_nan))
}

/// `a·b + c` in two roundings, as wide's `mul_add` without FMA.
#[target_feature(enable = "avx2")]
fn mul_add(a: __m256, b: __m256, c: __m256) -> __m256 {
    _mm256_add_ps(_mm256_mul_ps(a, b), c)
}

/// The lanes of `if_true` where `mask` is set, else of `if_false` (masks are all ones or zero).
#[target_feature(enable = "avx2")]
fn select(mask: __m256, if_true: __m256, if_false: __m256) -> __m256 {
    _mm256_blendv_ps(if_false, if_true, mask)
}

/// Whether every lane of `mask` is set.
#[target_feature(enable = "avx2")]
fn all(mask: __m256) -> bool {
    _mm256_movemask_ps(mask) == 0xFF
}

/// Whether any lane of `mask` is set.
#[target_feature(enable = "avx2")]
fn any(mask: __m256) -> bool {
    _mm256_movemask_ps(mask) != 0
}

/// `-x` by its sign bit.
#[target_feature(enable = "avx2")]
fn neg(x: __m256) -> __m256 {
    _mm256_xor_ps(x, _mm256_set1_ps(-0.0))
}

/// `|x|` by its sign bit.
#[target_feature(enable = "avx2")]
fn abs(x: __m256) -> __m256 {
    _mm256_and_ps(x, _mm256_castsi256_ps(_mm256_set1_epi32(i32::MAX)))
}

/// `x` with its sign flipped where `sign` is negative.
#[target_feature(enable = "avx2")]
fn flipsign(x: __m256, sign: __m256) -> __m256 {
    _mm256_xor_ps(x, _mm256_and_ps(sign, _mm256_set1_ps(-0.0)))
}

/// The lanes whose exponent is not all ones.
#[target_feature(enable = "avx2")]
fn is_finite(x: __m256) -> __m256 {
    let exponent = _mm256_set1_epi32(0xFF00_0000_u32 as i32);
    let shifted = _mm256_and_si256(_mm256_slli_epi32::<1>(_mm256_castps_si256(x)), exponent);
    let infinite = _mm256_cmpeq_epi32(shifted, exponent);
    _mm256_castsi256_ps(_mm256_xor_si256(infinite, _mm256_set1_epi32(-1)))
}

/// The NaN lanes.
#[target_feature(enable = "avx2")]
fn is_nan(x: __m256) -> __m256 {
    _mm256_cmp_ps::<_CMP_UNORD_Q>(x, x)
}

/// The `+∞` and `-∞` lanes, from the finite and NaN masks.
#[target_feature(enable = "avx2")]
fn infinities(x: __m256, finite: __m256, nan: __m256) -> (__m256, __m256) {
    let negative = _mm256_castsi256_ps(_mm256_srai_epi32::<31>(_mm256_castps_si256(x)));
    let not_finite = _mm256_xor_ps(finite, _mm256_castsi256_ps(_mm256_set1_epi32(-1)));
    let infinite = _mm256_andnot_ps(nan, not_finite);
    (_mm256_andnot_ps(negative, infinite), _mm256_and_ps(negative, infinite))
}

/// `+∞` in every lane.
#[target_feature(enable = "avx2")]
fn infinity() -> __m256 {
    _mm256_castsi256_ps(_mm256_set1_epi32(0x7F80_0000))
}

/// The NaN that wide's `exp` returns for NaN.
#[target_feature(enable = "avx2")]
fn nan_pow() -> __m256 {
    _mm256_castsi256_ps(_mm256_set1_epi32(0x7FC0_0000 | (0x101 & 0x003F_FFFF)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use wide::f32x8;

    /// A bit pattern from every 40009th one (all signs, exponents, NaN and infinities among
    /// them), a dense grid over the LSTM's working range, and the constants where wide branches
    /// with their neighbours.
    fn inputs() -> Vec<f32> {
        let mut values: Vec<f32> = (0..=u32::MAX).step_by(40_009).map(f32::from_bits).collect();
        values.extend((-20_000..20_000).map(|i| i as f32 * 1e-3));
        for edge in [
            0.0,
            2e-4,
            9.011,
            17.329,
            88.723,
            103.63,
            87.0,
            126.0 * std::f32::consts::LN_2,
        ] {
            for sign in [1.0, -1.0] {
                let mut value = sign * edge;
                for _ in 0..4 {
                    values.extend([value, -value]);
                    value = value.next_up();
                }
                value = sign * edge;
                for _ in 0..4 {
                    value = value.next_down();
                    values.extend([value, -value]);
                }
            }
        }
        values.extend([f32::INFINITY, f32::NEG_INFINITY, f32::NAN, f32::MIN_POSITIVE, f32::MAX]);
        values
    }

    /// Eight values at a time, then each value in all eight lanes (wide's early exits look at
    /// every lane), through `ours` and `wide`'s, compared bit for bit.
    fn bitwise_equal(name: &str, ours: fn(__m256) -> __m256, theirs: fn(f32x8) -> f32x8) {
        let values = inputs();
        let splats = values.iter().flat_map(|&v| [v; LANES]);
        let groups: Vec<f32> = values.iter().copied().chain(splats).collect();
        for group in groups.chunks(LANES) {
            let mut lanes = [0.0; LANES];
            lanes[..group.len()].copy_from_slice(group);
            let want = theirs(f32x8::from(lanes)).to_array();
            let mut got = [0.0; LANES];
            // SAFETY: the caller checked that the CPU has AVX2; `lanes` and `got` hold the
            // eight values that the unaligned load and store touch.
            unsafe { _mm256_storeu_ps(got.as_mut_ptr(), ours(_mm256_loadu_ps(lanes.as_ptr()))) };
            let bits = |v: [f32; LANES]| v.map(f32::to_bits);
            assert_eq!(bits(got), bits(want), "{name} of {lanes:?}: {got:?} against {want:?}");
        }
    }

    /// Runs `f` with AVX2 as a plain function pointer.
    macro_rules! ported {
        ($f:ident) => {{
            fn f(x: __m256) -> __m256 {
                // SAFETY: only called after `available()`.
                unsafe { $f(x) }
            }
            f
        }};
    }

    #[test]
    fn the_ported_functions_are_wides_bit_for_bit() {
        if !available() {
            return;
        }
        bitwise_equal("exp", ported!(exp), f32x8::exp);
        bitwise_equal("exp_m1", ported!(exp_m1), f32x8::exp_m1);
        bitwise_equal("tanh", ported!(tanh), f32x8::tanh);
        bitwise_equal("sigmoid", ported!(sigmoid), super::super::sigmoid);
    }

    #[test]
    fn the_ported_cell_writes_the_portable_cells_bits() {
        if !available() {
            return;
        }
        let values = inputs();
        let pick = |len: usize, from: usize| -> Vec<f32> {
            (0..len)
                .map(|i| values[(from + 7919 * i) % values.len()].clamp(-30.0, 30.0))
                .collect()
        };
        for (b, d) in [(1, 100), (3, 13), (2, 8)] {
            let (gx, gh, c) = (pick(b * 4 * d, 1), pick(b * 4 * d, 2), pick(b * d, 3));
            let zeroed = || CellRows {
                joint: vec![0.0; b * 2 * d],
                tape: vec![0.0; b * 5 * d],
            };
            let (mut ours, mut theirs) = (zeroed(), zeroed());
            // SAFETY: the CPU has AVX2.
            unsafe { forward(&gx, &gh, &c, [b, d], &mut ours) };
            super::super::portable_forward(&gx, &gh, &c, [b, d], &mut theirs);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&ours.joint), bits(&theirs.joint), "[{b}, {d}] joint");
            assert_eq!(bits(&ours.tape), bits(&theirs.tape), "[{b}, {d}] tape");
        }
    }
}
