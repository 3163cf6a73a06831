//! Per-axis normalization of 3-D positions: the consistency function works on
//! (x - mean) / std, stored with the checkpoint, and predictions are returned in metres.

use serde::{Deserialize, Serialize};
use tch::{Kind, Tensor};

use crate::error::{check_shape, Result};

/// Mean and standard deviation of each axis (x East, y North, z Up), metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoordNormalizer {
    /// Per-axis mean, m.
    pub mean: [f64; 3],
    /// Per-axis standard deviation, m (a degenerate axis gets 1 m).
    pub std: [f64; 3],
}

impl CoordNormalizer {
    /// The identity map (mean 0 m, std 1 m).
    pub const IDENTITY: CoordNormalizer = CoordNormalizer { mean: [0.0; 3], std: [1.0; 3] };

    /// Statistics of labelled positions `x` [N, 3], metres (population std; an axis whose std
    /// is below 1e-9 m gets std 1 m).
    pub fn fit(x: &Tensor) -> Result<Self> {
        check_shape("positions", x, &[-1, 3])?;
        let x = x.to_kind(Kind::Double);
        let mean = x.mean_dim(0, false, Kind::Double);
        let std = x.std_dim(0, false, false);
        let get = |t: &Tensor, i: i64| t.double_value(&[i]);
        let std = [0, 1, 2].map(|i| get(&std, i)).map(|s| if s > 1e-9 { s } else { 1.0 });
        Ok(Self { mean: [0, 1, 2].map(|i| get(&mean, i)), std })
    }

    fn row(v: &[f64; 3], like: &Tensor) -> Tensor {
        Tensor::from_slice(&v.map(|a| a as f32)).view([1, 3]).to_device(like.device())
    }

    /// Metres -> normalized units, [N, 3] -> [N, 3].
    pub fn normalize(&self, x: &Tensor) -> Tensor {
        (x.to_kind(Kind::Float) - Self::row(&self.mean, x)) / Self::row(&self.std, x)
    }

    /// Normalized units -> metres, [N, 3] -> [N, 3].
    pub fn denormalize(&self, x: &Tensor) -> Tensor {
        x * Self::row(&self.std, x) + Self::row(&self.mean, x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_round_trips_and_matches_hand_statistics() {
        let x = Tensor::from_slice(&[1.0f32, 10.0, 5.0, 3.0, 30.0, 5.0]).view([2, 3]);
        let n = CoordNormalizer::fit(&x).unwrap();
        // Means (1+3)/2 = 2, (10+30)/2 = 20, 5; population stds 1, 10, degenerate -> 1.
        assert_eq!(n.mean, [2.0, 20.0, 5.0]);
        assert_eq!(n.std, [1.0, 10.0, 1.0]);
        let back = n.denormalize(&n.normalize(&x));
        assert!((back - x).abs().max().double_value(&[]) < 1e-5);
    }
}
