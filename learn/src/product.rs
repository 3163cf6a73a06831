//! Product-of-experts fusion of whole single-station posteriors (beyond the paper's per-step
//! mean): p(x | h_1..h_M) is proportional to prod_m p(x | h_m) for stations with independent
//! noise and a flat prior. Each present station draws hypotheses alone; the pooled hypotheses
//! are importance-weighted by the product of every present station's kernel density estimate
//! at them over the pool's mixture density (deterministic-mixture importance sampling). A mode
//! that only one station supports, such as the mirror image a station on a symmetry plane
//! cannot tell from the truth, gets almost no weight.

use tch::{Kind, Tensor};

/// Snapshots per chunk of the pairwise distances, which take N x Q x P floats per station.
const CHUNK: i64 = 256;

/// Normalized importance weights [N, M P] of the pooled hypotheses `per_station` (M tensors
/// [N, P, 3], metres, pooled in station order) given `present` [M, N] (1 observed, 0 missing;
/// at least one per snapshot). Station m's kernel is an isotropic Gaussian whose bandwidth
/// follows its own hypotheses' spacing ([`neighbour_bandwidth`]).
pub(crate) fn product_weights(per_station: &[Tensor], present: &Tensor) -> Tensor {
    let n = present.size()[1];
    let chunks: Vec<Tensor> = (0..n)
        .step_by(CHUNK as usize)
        .map(|start| {
            let len = CHUNK.min(n - start);
            let part: Vec<Tensor> = per_station.iter().map(|s| s.narrow(0, start, len)).collect();
            chunk_weights(&part, &present.narrow(1, start, len))
        })
        .collect();
    Tensor::cat(&chunks, 0)
}

fn chunk_weights(per_station: &[Tensor], present: &Tensor) -> Tensor {
    let p = per_station[0].size()[1];
    let pool = Tensor::cat(per_station, 1);
    // log K_m(x_i) for every station m and pooled hypothesis i: [M, N, Q].
    let log_density: Vec<Tensor> = per_station
        .iter()
        .map(|s| {
            let bandwidth = neighbour_bandwidth(s, p).view([-1, 1]);
            let d2 = squared_distances(&pool, s);
            (d2 / (bandwidth.square() * -2.0).unsqueeze(-1)).logsumexp(2, false)
                - (p as f64).ln()
                - bandwidth.log() * 3.0
        })
        .collect();
    let log_density = Tensor::stack(&log_density, 0);
    let seen = present.gt(0.0).unsqueeze(-1).expand_as(&log_density);
    let product = log_density.where_self(&seen, &log_density.zeros_like()).sum_dim_intlist(0, false, None);
    let mixture = log_density.where_self(&seen, &log_density.full_like(f64::NEG_INFINITY)).logsumexp(0, false);
    // Hypotheses of a station that did not observe the snapshot are not in the pool.
    let owner_seen = present.gt(0.0).transpose(0, 1).repeat_interleave_self_int(p, 1, None);
    let log_w = (product - mixture)
        .where_self(&owner_seen, &Tensor::full([1], f64::NEG_INFINITY, (Kind::Float, pool.device())));
    log_w.softmax(1, Kind::Float)
}

/// Squared distances [N, Q, P] between the points `a` [N, Q, 3] and `b` [N, P, 3].
fn squared_distances(a: &Tensor, b: &Tensor) -> Tensor {
    (a.square().sum_dim_intlist(-1, true, None) + b.square().sum_dim_intlist(-1, false, None).unsqueeze(1)
        - a.bmm(&b.transpose(1, 2)) * 2.0)
        .clamp_min(0.0)
}

/// A station's kernel bandwidth [N]: the median over its `p` hypotheses `s` [N, p, 3] of the
/// distance to their k-th nearest neighbour among them, k = round(sqrt(p)). Unlike a global
/// spread (Silverman's rule), it follows the local density, so hypotheses spread along a thin
/// arc (a bistatic range ellipse) keep a kernel as narrow as the arc's spacing.
fn neighbour_bandwidth(s: &Tensor, p: i64) -> Tensor {
    let k = ((p as f64).sqrt().round() as i64).clamp(1, p - 1);
    let kth = squared_distances(s, s).kthvalue(k + 1, 2, false).0.sqrt();
    kth.median_dim(1, false).0.clamp_min(1e-6)
}

/// `n` draws per snapshot from the pooled hypotheses `pool` [N, Q, 3] with `weights` [N, Q],
/// by inverting the weights' cumulative sum at the uniform variates `u` [N, n] -> [N, n, 3].
pub(crate) fn resample(pool: &Tensor, weights: &Tensor, u: &Tensor) -> Tensor {
    let q = pool.size()[1];
    let cdf = weights.cumsum(1, Kind::Float);
    let total = cdf.narrow(1, q - 1, 1);
    let index =
        (u * total).contiguous().searchsorted(&cdf.contiguous(), false, false, "left", None::<Tensor>).clamp_max(q - 1);
    pool.gather(1, &index.unsqueeze(-1).expand([-1, -1, 3], false), false)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points(rows: &[[f32; 3]]) -> Tensor {
        let flat: Vec<f32> = rows.iter().flatten().copied().collect();
        Tensor::from_slice(&flat).view([1, rows.len() as i64, 3])
    }

    /// Station A is bimodal (half its hypotheses at +-10 m in y), station B is spread along x
    /// through the +10 mode only: the product keeps A's +10 mode and drops the mirror.
    #[test]
    fn the_mode_one_station_alone_supports_loses_its_weight() {
        let a: Vec<[f32; 3]> =
            (0..40).map(|i| [0.1 * (i % 5) as f32, if i % 2 == 0 { 10.0 } else { -10.0 }, 20.0]).collect();
        let b: Vec<[f32; 3]> = (0..40).map(|i| [-20.0 + i as f32, 10.0 + 0.05 * (i % 3) as f32, 20.0]).collect();
        let present = Tensor::ones([2, 1], (Kind::Float, tch::Device::Cpu));
        let w = product_weights(&[points(&a), points(&b)], &present);
        let pool = Tensor::cat(&[points(&a), points(&b)], 1);
        let mirror_weight = w.masked_select(&pool.select(2, 1).lt(0.0)).sum(Kind::Float).double_value(&[]);
        assert!(mirror_weight < 1e-3, "the mirror mode keeps {mirror_weight} of the weight");
        let estimate = (pool * w.unsqueeze(-1)).sum_dim_intlist(1, false, None);
        let y = estimate.double_value(&[0, 1]);
        assert!((y - 10.0).abs() < 0.5, "fused y = {y}");
    }

    /// A station that did not observe the snapshot neither weighs nor contributes hypotheses,
    /// and resampling draws only hypotheses of positive weight.
    #[test]
    fn a_missing_station_is_left_out_and_resampling_follows_the_weights() {
        let a = points(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]);
        let b = points(&[[50.0, 0.0, 0.0], [51.0, 0.0, 0.0]]);
        let present = Tensor::from_slice(&[1.0f32, 0.0]).view([2, 1]);
        let w = product_weights(&[a.shallow_clone(), b.shallow_clone()], &present);
        let got: Vec<f32> = Vec::try_from(w.view([-1])).unwrap();
        assert!(
            (got[0] - 0.5).abs() < 1e-5 && (got[1] - 0.5).abs() < 1e-5 && got[2] == 0.0 && got[3] == 0.0,
            "{got:?}"
        );
        let u = Tensor::from_slice(&[0.1f32, 0.6, 0.99]).view([1, 3]);
        let draws = resample(&Tensor::cat(&[a, b], 1), &w, &u);
        let x: Vec<f32> = Vec::try_from(draws.select(2, 0).view([-1])).unwrap();
        assert_eq!(x, vec![0.0, 1.0, 1.0]);
    }
}
