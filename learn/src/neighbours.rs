//! Nearest neighbours in feature space, for the ambiguity score of a single receiver (see the
//! `stress` study): for receiver m and test frame i with true position x_i, the k training frames
//! nearest to frame i in amplitude-feature space (Euclidean distance between the first
//! `amplitudes` normalized feature columns) have positions y_1..y_k; the score is
//! `s_m(i) = (1/k) sum_j |y_j - x_i|` (m).

use tch::{Kind, Tensor};

use crate::data::Frames;

/// The scores [len] (m) of receiver `m` at the snapshots `test_rows` of `test` against every
/// snapshot of `train` (the same receiver index), over the first `amplitudes` feature columns
/// with `k` neighbours (at most the training snapshots).
pub fn ambiguity_scores(
    test: &Frames,
    test_rows: &[usize],
    train: &Frames,
    m: usize,
    amplitudes: usize,
    k: usize,
) -> Vec<f64> {
    let (train_features, train_positions) = train.receiver(m);
    scores(
        &test.features_at(m, test_rows),
        train_features,
        &test.positions_at(test_rows),
        train_positions,
        amplitudes,
        k,
    )
}

/// Scores [N_test] (m) of one receiver: `test` [N_test, d] and `train` [N_train, d] features,
/// `train_positions` [N_train, 3] and `test_positions` [N_test, 3] (m); the first `amplitudes`
/// columns are compared, with `k` neighbours (at most N_train).
fn scores(
    test: &Tensor,
    train: &Tensor,
    test_positions: &Tensor,
    train_positions: &Tensor,
    amplitudes: usize,
    k: usize,
) -> Vec<f64> {
    let a = amplitudes as i64;
    let (test, train) = (test.narrow(1, 0, a).to_kind(Kind::Float), train.narrow(1, 0, a).to_kind(Kind::Float));
    let k = (k as i64).min(train.size()[0]).max(1);
    // Squared distances |t|^2 + |r|^2 - 2 t.r, in chunks of test rows to bound memory.
    let train_sq = train.square().sum_dim_intlist(1, false, None).unsqueeze(0);
    let mut out = Vec::with_capacity(test.size()[0] as usize);
    let n = test.size()[0];
    let mut start = 0;
    while start < n {
        let len = 1024.min(n - start);
        let t = test.narrow(0, start, len);
        let d = t.square().sum_dim_intlist(1, false, None).unsqueeze(1) + &train_sq - t.matmul(&train.tr()) * 2.0;
        let (_, idx) = d.topk(k, 1, false, true);
        let neighbours = train_positions.to_kind(Kind::Double).index_select(0, &idx.flatten(0, -1)).view([len, k, 3]);
        let truth = test_positions.to_kind(Kind::Double).narrow(0, start, len).unsqueeze(1);
        let s = (neighbours - truth).square().sum_dim_intlist(2, false, None).sqrt().mean_dim(1, false, Kind::Double);
        out.extend(Vec::<f64>::try_from(s).expect("a double tensor"));
        start += len;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_twin_far_away_raises_the_score() {
        // Training frames along x at y = +-10 m; features depend on x only (and on |y| for the
        // "unambiguous" receiver): the ambiguous one sees the mirror twin as a neighbour.
        let xs: Vec<f64> = (0..40).map(|i| i as f64).collect();
        let mut pos = Vec::new();
        let (mut blind, mut sighted) = (Vec::new(), Vec::new());
        for &x in &xs {
            for y in [-10.0, 10.0] {
                pos.extend([x, y, 20.0]);
                blind.extend([x, 0.0]);
                sighted.extend([x, y]);
            }
        }
        let t = |v: &[f64], c: i64| Tensor::from_slice(v).view([-1, c]);
        let (train_pos, blind, sighted) = (t(&pos, 3), t(&blind, 2), t(&sighted, 2));
        let test_pos = t(&[20.0, 10.0, 20.0], 3);
        let s_blind = scores(&t(&[20.0, 0.0], 2), &blind, &test_pos, &train_pos, 2, 2)[0];
        let s_sighted = scores(&t(&[20.0, 10.0], 2), &sighted, &test_pos, &train_pos, 2, 2)[0];
        assert!((s_blind - 10.0).abs() < 1e-9, "the twin 20 m away and the frame itself: {s_blind}");
        assert!(s_sighted < 1.0, "{s_sighted}");
    }
}
