//! The SSL loss of equations (5)-(7) against hand-computed values and its limits.

use skysense_learn::rng::NoiseRng;
use skysense_learn::{ssl_loss, SkySenseConfig, SslBatch, SslModel};
use tch::{Device, Kind, Tensor};

use crate::util::{tensor, torch_threads, toy_config};

/// Four frames: 0, 1, 2 of one segment at snapshots 0, 1, 3; frame 3 alone in another segment.
/// Projections (1, 0), (0, 2), (-3, 0), (0, -1): cosines c02 = c13 = -1, all others 0.
fn four_frames() -> (Tensor, Tensor, Tensor) {
    let zp = tensor(&[1.0, 0.0, 0.0, 2.0, -3.0, 0.0, 0.0, -1.0], 4, 2);
    let segment = Tensor::from_slice(&[7i64, 7, 7, 9]);
    let time = Tensor::from_slice(&[0i64, 1, 3, 0]);
    (zp, segment, time)
}

#[test]
fn hand_made_batch_gives_the_hand_computed_loss() {
    torch_threads();
    // tau = 0.5, rho_t = 1. Every row's denominator over k != i is e^0 + e^0 + e^-2 = 2.135335,
    // ln = 0.758624, so ln Q = -0.758624 for cosine 0 and -2.758624 for cosine -1.
    // Row 0: w01 = e^-0.5, w02 = e^-4.5 -> P = 0.982014, 0.017986;
    //        L0 = 0.982014 * 0.758624 + 0.017986 * 2.758624 = 0.794596.
    // Row 1: w10 = e^-0.5, w12 = e^-2 -> P = 0.817574, 0.182426; L1 = 0.758624.
    // Row 2: w20 = e^-4.5, w21 = e^-2 -> P = 0.075858, 0.924142;
    //        L2 = 0.075858 * 2.758624 + 0.924142 * 0.758624 = 0.910340.
    // Row 3 has no partner in its segment: it only appears in the denominators.
    // Loss = (0.794596 + 0.758624 + 0.910340) / 3 = 0.821187.
    let (zp, segment, time) = four_frames();
    let loss = ssl_loss(&zp, &segment, &time, 0.5, 1.0).double_value(&[]);
    assert!((loss - 0.821187).abs() < 2e-6, "{loss}");
}

#[test]
fn gradient_through_the_loss_is_finite_and_nonzero() {
    torch_threads();
    let (zp, segment, time) = four_frames();
    let zp = zp.set_requires_grad(true);
    ssl_loss(&zp, &segment, &time, 0.5, 1.0).backward();
    let g = zp.grad();
    assert_eq!(g.isfinite().all().int64_value(&[]), 1);
    assert!(g.abs().max().double_value(&[]) > 1e-3);
}

/// InfoNCE with the temporal neighbours (|t_i - t_j| = 1, same segment) as positives, in f64:
/// L = mean_i 1/|P_i| sum_{p in P_i} -(s_ip - ln sum_{k != i} e^{s_ik}), s = cos / tau.
fn info_nce(z: &[[f64; 3]], segment: &[i64], time: &[i64], tau: f64) -> f64 {
    let cos = |a: &[f64; 3], b: &[f64; 3]| {
        let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
        let n = |v: &[f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        dot / (n(a) * n(b))
    };
    let mut total = 0.0;
    for i in 0..z.len() {
        let lse = (0..z.len()).filter(|&k| k != i).map(|k| (cos(&z[i], &z[k]) / tau).exp()).sum::<f64>().ln();
        let pos: Vec<usize> =
            (0..z.len()).filter(|&j| segment[j] == segment[i] && (time[j] - time[i]).abs() == 1).collect();
        total += pos.iter().map(|&p| lse - cos(&z[i], &z[p]) / tau).sum::<f64>() / pos.len() as f64;
    }
    total / z.len() as f64
}

#[test]
fn vanishing_rho_t_reduces_to_info_nce_with_temporal_neighbours() {
    torch_threads();
    // Two segments of three consecutive snapshots; frame pairs two snapshots apart must drop out.
    let z = [[1.0, 0.2, -0.3], [0.5, 1.0, 0.1], [-0.2, 0.4, 1.0], [0.3, -1.0, 0.2], [1.0, 1.0, 1.0], [-0.6, 0.1, 0.2]];
    let segment = [0i64, 0, 0, 1, 1, 1];
    let time = [4i64, 5, 6, 10, 11, 12];
    let flat: Vec<f32> = z.iter().flatten().map(|v| *v as f32).collect();
    let loss = ssl_loss(&tensor(&flat, 6, 3), &Tensor::from_slice(&segment), &Tensor::from_slice(&time), 0.2, 1e-3);
    let want = info_nce(&z, &segment, &time, 0.2);
    assert!((loss.double_value(&[]) - want).abs() < 1e-4, "{} vs {want}", loss.double_value(&[]));
}

#[test]
fn pretraining_lowers_the_loss_on_contiguous_segments() {
    torch_threads();
    // Frames of a smooth 1-D trajectory seen through a fixed random linear map plus noise.
    let cfg: SkySenseConfig = toy_config(skysense_learn::BackboneKind::Mlp, 16);
    let mut ssl = SslModel::new(&cfg).unwrap();
    let mut rng = NoiseRng::new(11);
    let mix = rng.normal(&[2, 16], Device::Cpu);
    let mut batch = |offset: i64| {
        let time = Tensor::arange(128, (Kind::Int64, Device::Cpu)).remainder(32);
        let segment = Tensor::arange(128, (Kind::Int64, Device::Cpu)).divide_scalar_mode(32, "floor") + offset;
        let phase = (&time.to_kind(Kind::Float) * 0.1) + &segment.to_kind(Kind::Float) * 1.7;
        let pos = Tensor::stack(&[phase.cos(), phase.sin()], 1);
        let features = pos.mm(&mix) + rng.normal(&[128, 16], Device::Cpu) * 0.05;
        SslBatch { features, segment, time }
    };
    let first = ssl.loss(&batch(0)).unwrap().double_value(&[]);
    let last = ssl.pretrain((0..).map(|i| batch(4 * (i % 8))), 150).unwrap().expect("150 steps ran");
    assert!(last < first - 0.1, "loss {first} -> {last}");
    assert_eq!(ssl.step(), 150);
}
