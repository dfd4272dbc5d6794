//! highD lane geometry: lane centres from lane markings or from the tracks themselves.

use std::collections::BTreeMap;

use super::Row;
use crate::clip::{Lane, ObjectClass};

/// The lanes (clip frame) and mean lane width of each driving direction (1 and 2).
///
/// With markings, lane `j` lies between markings `j − 2` and `j − 1` of the upper markings
/// followed by the lower ones (highD's numbering: 2..=nu upper, nu+2..=nu+nl lower). Without,
/// each lane is centred on the mean centre of the boxes in it and the width is the median gap.
pub(super) fn lanes_by_direction(
    markings: Option<&(Vec<f64>, Vec<f64>)>,
    tracks: &BTreeMap<u64, BTreeMap<u64, Row>>,
    meta: &BTreeMap<u64, (ObjectClass, u8)>,
) -> BTreeMap<u8, (Vec<Lane>, f64)> {
    let mut centres: BTreeMap<u8, Vec<(i64, f64, f64)>> = BTreeMap::new(); // (id, image y centre, width)
    if let Some((upper, lower)) = markings {
        let all: Vec<f64> = upper.iter().chain(lower).copied().collect();
        let nu = upper.len() as i64;
        for j in 2..=all.len() as i64 {
            let dir = if j <= nu {
                1
            } else if j >= nu + 2 {
                2
            } else {
                continue;
            };
            let (a, b) = (all[j as usize - 2], all[j as usize - 1]);
            centres.entry(dir).or_default().push((j, (a + b) / 2.0, (b - a).abs()));
        }
    } else {
        let mut sums: BTreeMap<(u8, i64), (f64, usize)> = BTreeMap::new();
        for (id, track) in tracks {
            for r in track.values() {
                let slot = sums.entry((meta[id].1, r.lane_id)).or_default();
                *slot = (slot.0 + r.y + r.height / 2.0, slot.1 + 1);
            }
        }
        for ((dir, lane), (sum, n)) in sums {
            centres.entry(dir).or_default().push((lane, sum / n as f64, 0.0));
        }
        for list in centres.values_mut() {
            list.sort_by(|a, b| a.1.total_cmp(&b.1));
            let mut gaps: Vec<f64> = list.windows(2).map(|w| w[1].1 - w[0].1).collect();
            gaps.sort_by(f64::total_cmp);
            let width = gaps.get(gaps.len() / 2).copied().unwrap_or(3.5);
            list.iter_mut().for_each(|l| l.2 = width);
        }
    }
    [1u8, 2]
        .into_iter()
        .map(|dir| {
            let list = centres.remove(&dir).unwrap_or_default();
            let width = if list.is_empty() {
                3.5
            } else {
                list.iter().map(|l| l.2).sum::<f64>() / list.len() as f64
            };
            let sign = if dir == 1 { 1.0 } else { -1.0 };
            let lanes = list
                .into_iter()
                .map(|(id, c, _)| Lane {
                    id,
                    y_center_m: sign * c,
                })
                .collect();
            (dir, (lanes, width))
        })
        .collect()
}
