//! Multi-BS fusion of per-station proposals (section III-C): the consensus of the stations that
//! observed a snapshot, plain or weighted by each station's own predicted spread, or their
//! coordinate-wise median (robust to one station that is far off, e.g. a mis-surveyed one).

use serde::{Deserialize, Serialize};
use tch::{Kind, Tensor};

use crate::error::{check_shape, LearnError, Result};

/// How the proposals of the participating base stations are combined at each step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Fusion {
    /// The paper's rule: the plain mean over participating stations.
    #[default]
    Mean,
    /// Weight station m by 1 / (trace of the covariance of its own `probes` single-station
    /// hypotheses + 1e-6), per snapshot.
    InverseSpread {
        /// Hypotheses per station used to estimate its spread (>= 2).
        probes: usize,
    },
    /// The coordinate-wise median over the participating stations at each step (the mean of
    /// the two middle values for an even count): one outlying station among three or more
    /// cannot drag the estimate outside the others' range.
    Median,
    /// Product of the stations' whole posteriors (beyond the paper; [`crate::product`]): each
    /// station present draws `probes` hypotheses alone, and the pooled hypotheses are weighted
    /// by how well every station supports them, so a mode that one station alone proposes
    /// (a mirror image) is dropped. Estimates are the weighted mean of the pool; hypotheses
    /// are drawn from it by weight.
    Product {
        /// Hypotheses per station (>= 2).
        probes: usize,
    },
}

impl Fusion {
    /// The name in reports (`mean`, `median`, `inverse-spread`, `product`).
    pub fn name(self) -> &'static str {
        match self {
            Fusion::Mean => "mean",
            Fusion::Median => "median",
            Fusion::InverseSpread { .. } => "inverse-spread",
            Fusion::Product { .. } => "product",
        }
    }
}

/// Features of the M base stations for N snapshots, and which station saw which snapshot.
#[derive(Debug)]
pub struct Views {
    /// Features of the stations that observed at least one snapshot, each [N, d].
    pub(crate) features: Vec<Tensor>,
    /// Participation weights [M', N] (1 observed, 0 missing), float.
    pub(crate) present: Tensor,
}

impl Views {
    /// One entry per base station: `Some(h)` with h [N, d] if it observed the N snapshots, `None`
    /// if it did not take part. At least one station must be present.
    pub fn new(per_bs: &[Option<Tensor>]) -> Result<Self> {
        let features: Vec<Tensor> = per_bs.iter().flatten().map(Tensor::shallow_clone).collect();
        let n = features.first().ok_or(LearnError::NoView { snapshot: 0 })?.size()[0];
        let present = Tensor::ones([features.len() as i64, n], (Kind::Float, features[0].device()));
        Self::checked(features, present)
    }

    /// Features of M stations, each [N, d], and a mask `present` [N, M] (bool or 0/1) of the
    /// snapshots each station observed; a masked-out row's features are ignored.
    pub fn with_mask(features: Vec<Tensor>, present: &Tensor) -> Result<Self> {
        let n = features.first().ok_or(LearnError::NoView { snapshot: 0 })?.size()[0];
        check_shape("present mask", present, &[n, features.len() as i64])?;
        Self::checked(features, present.to_kind(Kind::Float).tr().contiguous())
    }

    fn checked(features: Vec<Tensor>, present: Tensor) -> Result<Self> {
        let n = present.size()[1];
        for f in &features {
            check_shape("station features", f, &[n, -1])?;
        }
        let seen = present.sum_dim_intlist(0, false, None);
        let missing = seen.le(0.0).nonzero();
        if missing.size()[0] > 0 {
            return Err(LearnError::NoView { snapshot: missing.int64_value(&[0, 0]) as usize });
        }
        Ok(Self { features, present })
    }

    /// Number of snapshots N.
    pub fn snapshots(&self) -> i64 {
        self.present.size()[1]
    }

    /// Number of participating stations M'.
    pub fn stations(&self) -> usize {
        self.features.len()
    }

    /// Station `m` alone on every snapshot (its spread is estimated even where it is masked
    /// out; the mask then zeroes its weight).
    pub(crate) fn station(&self, m: usize) -> Views {
        Views {
            features: vec![self.features[m].shallow_clone()],
            present: self.present.narrow(0, m as i64, 1).ones_like(),
        }
    }

    /// The snapshots `start..start + len`.
    pub(crate) fn narrow(&self, start: i64, len: i64) -> Views {
        Views {
            features: self.features.iter().map(|f| f.narrow(0, start, len)).collect(),
            present: self.present.narrow(1, start, len),
        }
    }

    /// Every snapshot repeated `n` times in a row (N -> N n), for hypotheses.
    pub(crate) fn repeat(&self, n: i64) -> Views {
        Views {
            features: self.features.iter().map(|f| f.repeat_interleave_self_int(n, 0, None)).collect(),
            present: self.present.repeat_interleave_self_int(n, 1, None),
        }
    }
}

/// How one sampler step combines the stations' proposals, resolved from a [`Fusion`] for one
/// batch.
#[derive(Debug)]
pub(crate) enum Combine {
    /// Weighted mean, weights [M, N] (zero for a missing station).
    Weighted(Tensor),
    /// Coordinate-wise median over the stations present, mask [M, N] (1 observed, 0 missing).
    Median(Tensor),
}

impl Combine {
    /// Combines `proposals` [M, N, 3] -> [N, 3].
    pub(crate) fn apply(&self, proposals: &Tensor) -> Tensor {
        match self {
            Combine::Weighted(weights) => fuse(proposals, weights),
            Combine::Median(present) => median(proposals, present),
        }
    }
}

/// Coordinate-wise median of `proposals` [M, N, 3] over the stations with `present` [M, N] > 0
/// (at least one per snapshot) -> [N, 3]: missing entries sort last as +inf, and with k stations
/// present the result is the mean of the sorted entries (k - 1) / 2 and k / 2 (integer division).
pub(crate) fn median(proposals: &Tensor, present: &Tensor) -> Tensor {
    let seen = present.gt(0.0).unsqueeze(-1).expand_as(proposals);
    let sorted = proposals.where_self(&seen, &proposals.full_like(f64::INFINITY)).sort(0, false).0;
    let count = present.gt(0.0).sum_dim_intlist(0, false, Kind::Int64);
    let pick =
        |index: Tensor| sorted.gather(0, &index.view([1, -1, 1]).expand([1, -1, 3], false), false).squeeze_dim(0);
    (pick((&count - 1).divide_scalar_mode(2, "floor")) + pick(count.divide_scalar_mode(2, "floor"))) * 0.5
}

/// Weighted mean of `proposals` [M, N, 3] with `weights` [M, N] (zero for a missing station)
/// -> [N, 3].
pub(crate) fn fuse(proposals: &Tensor, weights: &Tensor) -> Tensor {
    (proposals * weights.unsqueeze(-1)).sum_dim_intlist(0, false, None)
        / weights.sum_dim_intlist(0, false, None).unsqueeze(-1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_station_is_left_out_of_the_mean() {
        // Two stations, two snapshots; station 1 misses snapshot 0.
        let p =
            Tensor::from_slice(&[1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0, 100.0, 100.0, 7.0, 8.0, 9.0]).view([2, 2, 3]);
        let w = Tensor::from_slice(&[1.0f32, 1.0, 0.0, 1.0]).view([2, 2]);
        let f = fuse(&p, &w);
        let want = Tensor::from_slice(&[1.0f32, 2.0, 3.0, 5.5, 6.5, 7.5]).view([2, 3]);
        assert!((f - want).abs().max().double_value(&[]) < 1e-6);
    }

    #[test]
    fn median_ignores_one_outlier_and_missing_stations() {
        // Three stations, three snapshots, one coordinate shown per row (all three equal).
        // Snapshot 0: all present, station 2 is 100 m off -> the middle value 2.
        // Snapshot 1: station 0 missing (its 1000 is ignored) -> mean of 4 and 6 = 5.
        // Snapshot 2: only station 1 present -> its own 7.
        let per_station = [[1.0f32, 1000.0, -50.0], [2.0, 4.0, 7.0], [102.0, 6.0, 9.0]];
        let p = Tensor::from_slice(&per_station.iter().flatten().flat_map(|&v| [v; 3]).collect::<Vec<f32>>())
            .view([3, 3, 3]);
        let present = Tensor::from_slice(&[1.0f32, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0]).view([3, 3]);
        let got = Combine::Median(present.shallow_clone()).apply(&p);
        let want = Tensor::from_slice(&[2.0f32, 5.0, 7.0]).view([3, 1]).expand([3, 3], false);
        assert!((&got - want).abs().max().double_value(&[]) < 1e-6, "{got}");
        // The mean of snapshot 0 is dragged 33 m towards the outlier; the median is not.
        let mean = Combine::Weighted(present).apply(&p);
        assert!((mean.double_value(&[0, 0]) - 35.0).abs() < 1e-4);
    }

    #[test]
    fn median_fusion_is_a_config_value() {
        let fusion: Fusion = serde_json::from_str(r#""median""#).unwrap();
        assert_eq!(fusion, Fusion::Median);
    }

    #[test]
    fn a_snapshot_nobody_saw_is_an_error() {
        let h = Tensor::zeros([3, 4], (Kind::Float, tch::Device::Cpu));
        let mask = Tensor::from_slice(&[1i64, 0, 0, 0, 1, 1]).view([3, 2]).to_kind(Kind::Bool);
        let err = Views::with_mask(vec![h.shallow_clone(), h], &mask).unwrap_err();
        assert!(matches!(err, LearnError::NoView { snapshot: 1 }), "{err}");
    }
}
