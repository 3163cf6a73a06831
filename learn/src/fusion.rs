//! Multi-BS fusion of per-station proposals (section III-C): the consensus of the stations that
//! observed a snapshot, plain or weighted by each station's own predicted spread.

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
        Views { features: vec![self.features[m].shallow_clone()], present: self.present.narrow(0, m as i64, 1).ones_like() }
    }

    /// Every snapshot repeated `n` times in a row (N -> N n), for hypotheses.
    pub(crate) fn repeat(&self, n: i64) -> Views {
        Views {
            features: self.features.iter().map(|f| f.repeat_interleave_self_int(n, 0, None)).collect(),
            present: self.present.repeat_interleave_self_int(n, 1, None),
        }
    }
}

/// Weighted mean of `proposals` [M, N, 3] with `weights` [M, N] (zero for a missing station)
/// -> [N, 3].
pub(crate) fn fuse(proposals: &Tensor, weights: &Tensor) -> Tensor {
    (proposals * weights.unsqueeze(-1)).sum_dim_intlist(0, false, None) / weights.sum_dim_intlist(0, false, None).unsqueeze(-1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_station_is_left_out_of_the_mean() {
        // Two stations, two snapshots; station 1 misses snapshot 0.
        let p = Tensor::from_slice(&[1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0, 100.0, 100.0, 7.0, 8.0, 9.0]).view([2, 2, 3]);
        let w = Tensor::from_slice(&[1.0f32, 1.0, 0.0, 1.0]).view([2, 2]);
        let f = fuse(&p, &w);
        let want = Tensor::from_slice(&[1.0f32, 2.0, 3.0, 5.5, 6.5, 7.5]).view([2, 3]);
        assert!((f - want).abs().max().double_value(&[]) < 1e-6);
    }

    #[test]
    fn a_snapshot_nobody_saw_is_an_error() {
        let h = Tensor::zeros([3, 4], (Kind::Float, tch::Device::Cpu));
        let mask = Tensor::from_slice(&[1i64, 0, 0, 0, 1, 1]).view([3, 2]).to_kind(Kind::Bool);
        let err = Views::with_mask(vec![h.shallow_clone(), h], &mask).unwrap_err();
        assert!(matches!(err, LearnError::NoView { snapshot: 1 }), "{err}");
    }
}
