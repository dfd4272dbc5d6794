//! Inter-rater agreement: Krippendorff's α for nominal, ordinal, interval and ratio data with
//! missing ratings, computed from the coincidence matrix (Krippendorff, "Computing Krippendorff's
//! Alpha-Reliability", 2011).
//!
//! Input is a units × raters table of `Option<f64>`; units with fewer than two ratings are not
//! pairable and are ignored. α = 1 − D_o / D_e with
//! D_o = Σ_ck o_ck δ²_ck / n and D_e = Σ_ck n_c n_k δ²_ck / (n (n − 1)),
//! where o_ck counts ordered value pairs within a unit, each weighted 1 / (m_u − 1).

use std::collections::BTreeMap;

/// The level of measurement, which picks the difference function δ².
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// δ² = 0 if equal, else 1.
    Nominal,
    /// δ² = (Σ_{g from c to k} n_g − (n_c + n_k) / 2)², from the value ranks.
    Ordinal,
    /// δ² = (c − k)².
    Interval,
    /// δ² = ((c − k) / (c + k))².
    Ratio,
}

/// One unit's ratings: (rater index, value), each rater at most once.
pub type Unit = Vec<(usize, f64)>;

/// The units of a dense units × raters table (`None` is a missing rating).
pub fn units_of(table: &[Vec<Option<f64>>]) -> Vec<Unit> {
    table
        .iter()
        .map(|row| row.iter().enumerate().filter_map(|(r, v)| v.map(|v| (r, v))).collect())
        .collect()
}

/// The distinct values of some units, ascending, and a lookup from value to position.
struct Values(Vec<f64>);

impl Values {
    fn of(units: &[Unit]) -> Self {
        let mut index: BTreeMap<u64, f64> = BTreeMap::new();
        for &(_, v) in units.iter().flatten() {
            index.insert(ordered_bits(v), v);
        }
        Self(index.values().copied().collect())
    }

    fn position(&self, v: f64) -> usize {
        self.0
            .binary_search_by(|x| ordered_bits(*x).cmp(&ordered_bits(v)))
            .expect("value was indexed")
    }
}

/// δ² between the values at positions c and k, the ordinal one from the marginals `n_c`.
fn delta2(values: &[f64], n_c: &[f64], level: Level, c: usize, k: usize) -> f64 {
    let (vc, vk) = (values[c], values[k]);
    match level {
        Level::Nominal => f64::from(u8::from(c != k)),
        Level::Interval => (vc - vk).powi(2),
        Level::Ratio if vc + vk == 0.0 => 0.0,
        Level::Ratio => ((vc - vk) / (vc + vk)).powi(2),
        Level::Ordinal => {
            let (lo, hi) = (c.min(k), c.max(k));
            let between: f64 = n_c[lo..=hi].iter().sum();
            (between - (n_c[c] + n_c[k]) / 2.0).powi(2)
        }
    }
}

/// The coincidence matrix of a reliability table over its distinct values.
struct Coincidences {
    /// Distinct values, ascending.
    values: Vec<f64>,
    /// o[c][k]: weighted count of ordered pairs (c, k) within units.
    o: Vec<Vec<f64>>,
    /// n_c: marginal count of each value.
    n_c: Vec<f64>,
}

impl Coincidences {
    /// Builds the matrix; `pair_filter(i, j)` says whether raters i and j's values are paired.
    fn new(units: &[Unit], pair_filter: impl Fn(usize, usize) -> bool) -> Self {
        let values = Values::of(units);
        let mut o = vec![vec![0.0; values.0.len()]; values.0.len()];
        for unit in units.iter().filter(|u| u.len() >= 2) {
            let weight = 1.0 / (unit.len() as f64 - 1.0);
            for &(ri, vi) in unit {
                for &(rj, vj) in unit {
                    if ri != rj && pair_filter(ri, rj) {
                        o[values.position(vi)][values.position(vj)] += weight;
                    }
                }
            }
        }
        let n_c = o.iter().map(|row| row.iter().sum()).collect();
        Self {
            values: values.0,
            o,
            n_c,
        }
    }

    fn delta2(&self, level: Level, c: usize, k: usize) -> f64 {
        delta2(&self.values, &self.n_c, level, c, k)
    }

    /// Σ_ck o_ck δ²_ck.
    fn observed(&self, level: Level) -> f64 {
        self.pairs().map(|(c, k)| self.o[c][k] * self.delta2(level, c, k)).sum()
    }

    /// (Σ_ck n_c n_k δ²_ck, n): the expected disagreement numerator and the pairable count.
    fn expected(&self, level: Level) -> (f64, f64) {
        let sum = self
            .pairs()
            .map(|(c, k)| self.n_c[c] * self.n_c[k] * self.delta2(level, c, k))
            .sum();
        (sum, self.n_c.iter().sum())
    }

    fn pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        let n = self.values.len();
        (0..n).flat_map(move |c| (0..n).map(move |k| (c, k)))
    }
}

/// Maps an f64 to bits that sort like the number (for the ordered value index).
fn ordered_bits(v: f64) -> u64 {
    let bits = v.to_bits();
    if bits >> 63 == 1 { !bits } else { bits | (1 << 63) }
}

/// Krippendorff's α of a units × raters table; `None` when there is no expected disagreement
/// (fewer than two pairable values, or every value identical).
pub fn krippendorff_alpha(table: &[Vec<Option<f64>>], level: Level) -> Option<f64> {
    unit_alpha(&units_of(table), level)
}

/// Krippendorff's α of units given as (rater, value) lists (see [`krippendorff_alpha`]).
pub fn unit_alpha(units: &[Unit], level: Level) -> Option<f64> {
    let all = Coincidences::new(units, |_, _| true);
    let (expected, n) = all.expected(level);
    if n < 2.0 || expected == 0.0 {
        return None;
    }
    Some(1.0 - (n - 1.0) * all.observed(level) / expected)
}

/// α of one rater against the rest: the observed disagreement counts only pairs between rater
/// `rater` and the others (normalised by their number), the expected disagreement comes from the
/// whole table. 1 is perfect agreement with the others, 0 chance level.
pub fn rater_alpha(table: &[Vec<Option<f64>>], rater: usize, level: Level) -> Option<f64> {
    let raters = table.iter().map(Vec::len).max().unwrap_or(0);
    rater_alphas(&units_of(table), raters, level)
        .get(rater)
        .copied()
        .flatten()
}

/// [`rater_alpha`] of every rater `0..raters` at once, in time linear in the pairs within units
/// (Σ m², not raters × table): the own pairs' marginals first, then their disagreement.
pub fn rater_alphas(units: &[Unit], raters: usize, level: Level) -> Vec<Option<f64>> {
    let all = Coincidences::new(units, |_, _| true);
    let (expected, n) = all.expected(level);
    let values = Values(all.values.clone());
    let position = |v: f64| values.position(v);
    let values = &values.0;
    let pairable = || units.iter().filter(|u| u.len() >= 2);
    // n_c of each rater's own pairs (r, j) and (j, r): the ordinal δ² reads them.
    let mut own_n_c = vec![vec![0.0; values.len()]; raters];
    for unit in pairable() {
        let weight = 1.0 / (unit.len() as f64 - 1.0);
        for &(r, v) in unit {
            let own = &mut own_n_c[r];
            own[position(v)] += weight * (unit.len() as f64 - 1.0);
            for &(_, w) in unit.iter().filter(|&&(j, _)| j != r) {
                own[position(w)] += weight;
            }
        }
    }
    let mut own_observed = vec![0.0; raters];
    for unit in pairable() {
        let weight = 1.0 / (unit.len() as f64 - 1.0);
        for &(r, v) in unit {
            let c = position(v);
            for &(_, w) in unit.iter().filter(|&&(j, _)| j != r) {
                own_observed[r] += 2.0 * weight * delta2(values, &own_n_c[r], level, c, position(w));
            }
        }
    }
    let expected_rate = expected / (n * (n - 1.0));
    (0..raters)
        .map(|r| {
            let own_n: f64 = own_n_c[r].iter().sum();
            if n < 2.0 || expected == 0.0 || own_n == 0.0 {
                return None;
            }
            Some(1.0 - own_observed[r] / own_n / expected_rate)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Krippendorff (2011), section C: 4 observers × 12 units, nominal values 1..5, `None` missing.
    fn worked_example() -> Vec<Vec<Option<f64>>> {
        let rows: [[u8; 12]; 4] = [
            [1, 2, 3, 3, 2, 1, 4, 1, 2, 0, 0, 0],
            [1, 2, 3, 3, 2, 2, 4, 1, 2, 5, 0, 3],
            [0, 3, 3, 3, 2, 3, 4, 2, 2, 5, 1, 0],
            [1, 2, 3, 3, 2, 4, 4, 1, 2, 5, 1, 0],
        ];
        (0..12)
            .map(|u| rows.iter().map(|r| (r[u] != 0).then_some(f64::from(r[u]))).collect())
            .collect()
    }

    fn round3(v: Option<f64>) -> f64 {
        (v.unwrap() * 1000.0).round() / 1000.0
    }

    #[test]
    fn matches_the_published_worked_example() {
        let table = worked_example();
        assert_eq!(round3(krippendorff_alpha(&table, Level::Nominal)), 0.743);
        assert_eq!(round3(krippendorff_alpha(&table, Level::Interval)), 0.849);
        assert_eq!(round3(krippendorff_alpha(&table, Level::Ordinal)), 0.815);
        assert_eq!(round3(krippendorff_alpha(&table, Level::Ratio)), 0.797);
    }

    #[test]
    fn perfect_and_degenerate_tables() {
        let same = vec![
            vec![Some(1.0), Some(1.0)],
            vec![Some(-2.0), Some(-2.0)],
            vec![Some(0.0), None],
        ];
        assert_eq!(krippendorff_alpha(&same, Level::Interval), Some(1.0));
        let constant = vec![vec![Some(1.0), Some(1.0)], vec![Some(1.0), Some(1.0)]];
        assert_eq!(krippendorff_alpha(&constant, Level::Interval), None);
        let unpairable = vec![vec![Some(1.0), None], vec![None, Some(2.0)]];
        assert_eq!(krippendorff_alpha(&unpairable, Level::Nominal), None);
    }

    /// The per-rater α from its definition: the coincidences of the rater's own pairs alone.
    fn rater_alpha_by_definition(table: &[Vec<Option<f64>>], rater: usize, level: Level) -> Option<f64> {
        let units = units_of(table);
        let all = Coincidences::new(&units, |_, _| true);
        let (expected, n) = all.expected(level);
        let own = Coincidences::new(&units, |i, j| i == rater || j == rater);
        let own_n: f64 = own.n_c.iter().sum();
        if n < 2.0 || expected == 0.0 || own_n == 0.0 {
            return None;
        }
        Some(1.0 - own.observed(level) / own_n / (expected / (n * (n - 1.0))))
    }

    #[test]
    fn every_raters_alpha_at_once_matches_the_definition_at_every_level() {
        let mut table = worked_example();
        table.push(vec![Some(5.0), None, None, None]);
        for level in [Level::Nominal, Level::Ordinal, Level::Interval, Level::Ratio] {
            let all = rater_alphas(&units_of(&table), 4, level);
            for (rater, alpha) in all.iter().enumerate() {
                let expected = rater_alpha_by_definition(&table, rater, level);
                match (alpha, expected) {
                    (Some(a), Some(e)) => assert!((a - e).abs() < 1e-12, "{level:?} rater {rater}: {a} vs {e}"),
                    (a, e) => assert_eq!(*a, e, "{level:?} rater {rater}"),
                }
            }
        }
    }

    #[test]
    fn a_contrarian_rater_scores_below_the_others() {
        // Raters 0 and 1 agree; rater 2 inverts the scale.
        let table: Vec<Vec<Option<f64>>> = [-2.0, -1.0, 0.0, 1.0, 2.0, 2.0, -2.0]
            .iter()
            .map(|&v| vec![Some(v), Some(v), Some(-v)])
            .collect();
        let good = rater_alpha(&table, 0, Level::Interval).unwrap();
        let bad = rater_alpha(&table, 2, Level::Interval).unwrap();
        assert!(bad < 0.0 && good > bad, "good {good}, bad {bad}");
    }
}
