//! Fusion under a controlled ambiguity (issue 8): on `mirror-ambiguity`, RX0 lies on the scene's
//! symmetry plane y = 0, so its CSI is the same for a UAV at (x, y, z) and at (x, -y, z). A
//! SkySense model (consistency training along the ODE, which keeps modes) conditioned on RX0
//! alone must put its hypotheses on both mirrored places; fused with the off-plane RX1 by the
//! product of the two posteriors (`Fusion::Product`) it must keep only the true one. The claim
//! asserted is the ordering: product fusion beats the paper's per-step mean fusion, which
//! beats RX0 alone (the mean of two stations' proposals leaves the mirror but lies on neither
//! station's range ellipse). Over 5 seeds at 1 and 3 at 2 libtorch threads (`scripts/test_spread`,
//! BENCHMARKS.md): product 7.3-11.3 m, mean fusion 14.3-17.8 m, RX0 alone 23.8-26.0 m; the
//! ratios product / mean fusion 0.51-0.64 and mean fusion / RX0 alone 0.59-0.72 are asserted
//! below 0.85, which an equal-weight fusion (ratio 1) fails. Against the discriminative baseline
//! on the same pairs with its mean fusion (14.9-19.3 m), product fusion is 0.48-0.62x (seed
//! offsets 0-4, 1 thread), asserted below 0.8.
//!
//! The UAV hovers at 20 m at uniformly drawn places; each receiver's CSI is the echo alone (the
//! static channel removed exactly) with the scene's noise, through the front end (64 taps,
//! amplitude and phase as sincos).

use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skysense_dsp::frontend::{ClutterKind, FrontEnd, FrontEndConfig, PhaseForm};
use skysense_learn::baselines::{Discriminative, Localizer};
use skysense_learn::consistency::{IctConfig, Objective};
use skysense_learn::{
    BackboneConfig, BackboneKind, ConsistencyModel, CoordNormalizer, EncoderConfig, EncoderTraining, Frames, Fusion,
    ReceiverFeatures, Sampling, SkySenseConfig, Views,
};
use skysense_sim::{Scene, Simulator, TargetState, Vec3};
use tch::{Kind, Tensor};

use crate::util::{record, seed, torch_threads};

const HEIGHT_M: f64 = 20.0;
const TAPS: usize = 64;

/// The scene's simulator and the front end.
fn setup() -> (Simulator, FrontEnd) {
    torch_threads();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/mirror-ambiguity.toml");
    let sim = Simulator::new(&Scene::from_file(&path).unwrap_or_else(|e| panic!("{e}")));
    let config = FrontEndConfig {
        taps: TAPS,
        clutter: ClutterKind::None,
        phase: PhaseForm::Sincos,
        ..FrontEndConfig::default()
    };
    let front_end = FrontEnd::new(config, 1, sim.radio().num_subcarriers).unwrap();
    (sim, front_end)
}

/// Features [N, d] of receiver `rx` for a UAV hovering at each of `places`.
fn features(sim: &Simulator, front_end: &FrontEnd, rx: usize, places: &[Vec3], rng: &mut ChaCha8Rng) -> Tensor {
    let rows: Vec<f32> = places
        .iter()
        .flat_map(|&position| {
            let state = TargetState { position, velocity: Vec3::ZERO };
            let mut echo = sim.cfr_of_paths(rx, &sim.target_paths(rx, &state));
            sim.add_noise(&mut echo, rng);
            front_end.features(&echo.data)
        })
        .collect();
    Tensor::from_slice(&rows).view([places.len() as i64, -1])
}

/// `n` places at 20 m, uniform over x in [-50, 50], |y| in [y_min, 28] (either side).
fn places(n: usize, y_min: f64, rng: &mut ChaCha8Rng) -> Vec<Vec3> {
    (0..n)
        .map(|_| {
            let y = rng.random_range(y_min..28.0) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            Vec3::new(rng.random_range(-50.0..50.0), y, HEIGHT_M)
        })
        .collect()
}

fn positions(places: &[Vec3]) -> Tensor {
    let flat: Vec<f32> = places.iter().flat_map(|p| [p.x as f32, p.y as f32, p.z as f32]).collect();
    Tensor::from_slice(&flat).view([places.len() as i64, 3])
}

/// Per-feature standard deviation of `train` ([N, d] -> [1, d]), at least 1e-12.
fn standard_deviation(train: &Tensor) -> Tensor {
    train.std_dim(0, false, true).clamp_min(1e-12)
}

/// Per-feature standardization with statistics of `train` ([N, d]), applied to `x`.
fn standardize(x: &Tensor, train: &Tensor) -> Tensor {
    (x - train.mean_dim(0, true, Kind::Float)) / standard_deviation(train)
}

#[test]
fn on_plane_receiver_is_bimodal_and_fusion_keeps_the_true_mode() {
    let (sim, front_end) = setup();
    let mut rng = ChaCha8Rng::seed_from_u64(seed(21));
    let train = places(4000, 0.0, &mut rng);
    let test = places(24, 15.0, &mut rng);
    let raw: Vec<(Tensor, Tensor)> = (0..2)
        .map(|rx| (features(&sim, &front_end, rx, &train, &mut rng), features(&sim, &front_end, rx, &test, &mut rng)))
        .collect();
    let (h_train, h_test): (Vec<Tensor>, Vec<Tensor>) =
        raw.iter().map(|(tr, te)| (standardize(tr, tr), standardize(te, tr))).unzip();

    // One learner on both receivers' (features, position) pairs.
    let x_train = positions(&train);
    let h_all = Tensor::cat(&h_train, 0);
    let x_all = Tensor::cat(&[&x_train, &x_train], 0);
    let mut cfg = SkySenseConfig::default();
    let d = front_end.feature_len() as i64;
    cfg.encoder =
        EncoderConfig { input_dim: d, width: 128, depth: 1, latent_dim: 32, projector_width: 32, projection_dim: 16 };
    cfg.backbone = BackboneConfig::small(BackboneKind::Mlp);
    cfg.consistency.objective = Objective::ImprovedCt(IctConfig::default());
    cfg.consistency.sigma_max = 2.0;
    cfg.train.encoder = EncoderTraining::Scratch;
    cfg.train.steps = 4000;
    cfg.train.log_every = 0;
    cfg.seed = seed(3);
    let mut model = ConsistencyModel::new(&cfg, CoordNormalizer::fit(&x_train).unwrap()).unwrap();
    let pairs = x_all.size()[0];
    let mut draw = ChaCha8Rng::seed_from_u64(seed(4));
    model
        .fit(std::iter::repeat_with(|| {
            let idx: Vec<i64> = (0..256).map(|_| draw.random_range(0..pairs)).collect();
            let idx = Tensor::from_slice(&idx);
            (h_all.index_select(0, &idx), x_all.index_select(0, &idx))
        }))
        .unwrap();

    let (n, steps) = (200, 4);
    let alone = model.sample_hypotheses(&[Some(h_test[0].shallow_clone()), None], n, steps).unwrap();
    let both = Views::new(&[Some(h_test[0].shallow_clone()), Some(h_test[1].shallow_clone())]).unwrap();
    let product = Sampling { steps, fusion: Fusion::Product { probes: n } };
    let fused = model.sample_hypotheses_with(&both, n, product).unwrap();
    let mean_fused = model.sample_hypotheses_with(&both, n, Sampling::steps(steps)).unwrap();
    let truth = positions(&test);
    let mirror_places: Vec<Vec3> = test.iter().map(|p| Vec3::new(p.x, -p.y, p.z)).collect();
    let mirror = positions(&mirror_places);
    // Distances [T, n] of every hypothesis to the true place and to its mirror image.
    let dist = |h: &Tensor, x: &Tensor| (h - x.unsqueeze(1)).norm_scalaropt_dim(2, [2], false);
    let mean = |t: &Tensor| t.to_kind(Kind::Float).mean(Kind::Float).double_value(&[]);
    // A hypothesis is "at" a place when within a quarter of the mirror distance 2|y| of it.
    let radius = (truth.select(1, 1).abs() * 0.5).unsqueeze(1);
    let (d_true, d_mirror) = (dist(&alone.samples, &truth), dist(&alone.samples, &mirror));
    let at_true = mean(&d_true.lt_tensor(&radius));
    let at_mirror = mean(&d_mirror.lt_tensor(&radius));
    let alone_error = mean(&d_true);
    let fused_d = dist(&fused.samples, &truth);
    let fused_error = mean(&fused_d);
    let fused_at_mirror = mean(&dist(&fused.samples, &mirror).lt_tensor(&radius));
    let mean_fused_error = mean(&dist(&mean_fused.samples, &truth));

    // The discriminative baseline on the same pairs, steps and batches, fused by its mean.
    let mut regressor = Discriminative::new(&cfg, CoordNormalizer::fit(&x_train).unwrap()).unwrap();
    let mut draw = ChaCha8Rng::seed_from_u64(seed(4));
    for _ in 0..cfg.train.steps {
        let idx: Vec<i64> = (0..256).map(|_| draw.random_range(0..pairs)).collect();
        let idx = Tensor::from_slice(&idx);
        regressor.train_step(&h_all.index_select(0, &idx), &x_all.index_select(0, &idx)).unwrap();
    }
    let estimate = regressor.predict(&[Some(h_test[0].shallow_clone()), Some(h_test[1].shallow_clone())], 1).unwrap();
    let regression_error = mean(&(&estimate - &truth).norm_scalaropt_dim(2, [1], false));
    eprintln!(
        "RX0 alone: {at_true:.3} of hypotheses at the true place, {at_mirror:.3} at its mirror, error {alone_error:.2} m; \
         RX0+RX1: product fusion error {fused_error:.2} m, {fused_at_mirror:.3} at the mirror; mean fusion error {mean_fused_error:.2} m; \
         discriminative, mean fusion {regression_error:.2} m"
    );
    record(
        "mirror-fusion",
        &[
            ("at_true", at_true),
            ("at_mirror", at_mirror),
            ("alone_m", alone_error),
            ("product_m", fused_error),
            ("mean_fusion_m", mean_fused_error),
            ("product_at_mirror", fused_at_mirror),
            ("discriminative_mean_fusion_m", regression_error),
            ("product_over_discriminative", fused_error / regression_error),
        ],
    );
    assert!(
        at_true >= 0.2 && at_mirror >= 0.2,
        "RX0 alone is not bimodal: {at_true} at the truth, {at_mirror} at the mirror"
    );
    assert!(
        (at_true - at_mirror).abs() <= 0.15,
        "a receiver on the symmetry plane favours one side: {at_true} against {at_mirror}"
    );
    assert!(
        fused_error <= 0.85 * mean_fused_error,
        "product fusion {fused_error} m against the mean fusion's {mean_fused_error} m (want 15% less)"
    );
    assert!(
        mean_fused_error <= 0.85 * alone_error,
        "mean fusion {mean_fused_error} m against {alone_error} m for RX0 alone (want 15% less)"
    );
    // The comparison, same inputs: measured 0.48-0.62 over seed offsets 0-4 (1 thread;
    // the target is 0.5).
    let against_baseline = fused_error / regression_error;
    assert!(
        against_baseline <= 0.8,
        "product fusion {fused_error} m against the discriminative baseline's mean fusion {regression_error} m"
    );
    // Measured 0.067-0.108 (RX0 alone: 0.35-0.42).
    assert!(fused_at_mirror <= 0.2, "fusion keeps {fused_at_mirror} of the hypotheses at the mirror");
}

/// The ambiguity score (`skysense_learn::neighbours`, drawn by `stress`) on the same scene: RX0's score is high far from the
/// symmetry plane, where a mirror twin far away has its features, and low near it; the off-plane
/// RX1 has no mirror twin and scores low at the same far places.
#[test]
fn ambiguity_score_is_high_at_mirrored_positions_only() {
    let (sim, front_end) = setup();
    let mut rng = ChaCha8Rng::seed_from_u64(seed(31));
    let train = places(4000, 0.0, &mut rng);
    let far = places(60, 18.0, &mut rng);
    let near: Vec<Vec3> = places(60, 0.0, &mut rng).into_iter().map(|p| Vec3::new(p.x, p.y / 10.0, p.z)).collect();
    let d = front_end.feature_len();
    let amplitudes = FrontEndConfig { phase: PhaseForm::Sincos, ..FrontEndConfig::default() }.amplitude_len(d);
    let score = |rx: usize, test: &[Vec3], rng: &mut ChaCha8Rng| {
        let h_train = features(&sim, &front_end, rx, &train, rng);
        let h_test = features(&sim, &front_end, rx, test, rng);
        // Both standardized with the training frames' statistics, as a run's corpus is.
        let flat = |t: &Tensor| Vec::<f32>::try_from(t.flatten(0, -1)).unwrap();
        let (mean, std) = (flat(&h_train.mean_dim(0, false, Kind::Float)), flat(&standard_deviation(&h_train)));
        let frames = |h: &Tensor, places: &[Vec3]| {
            let raw = flat(h);
            let at: Vec<[f64; 3]> = places.iter().map(|p| [p.x, p.y, p.z]).collect();
            let receiver = ReceiverFeatures { raw: &raw, mean: &mean, std: &std };
            Frames::new(&[receiver], d, &at, vec![0; places.len()], vec![true; places.len()]).unwrap()
        };
        let rows: Vec<usize> = (0..test.len()).collect();
        let s = skysense_learn::neighbours::ambiguity_scores(
            &frames(&h_test, test),
            &rows,
            &frames(&h_train, &train),
            0,
            amplitudes,
            8,
        );
        s.iter().sum::<f64>() / s.len() as f64
    };
    let (rx0_far, rx0_near, rx1_far) = (score(0, &far, &mut rng), score(0, &near, &mut rng), score(1, &far, &mut rng));
    eprintln!(
        "mean ambiguity score: RX0 far from the plane {rx0_far:.2} m, near it {rx0_near:.2} m; RX1 far {rx1_far:.2} m"
    );
    record(
        "mirror-ambiguity-score",
        &[("rx0_far_over_near", rx0_far / rx0_near), ("rx0_far_over_rx1_far", rx0_far / rx1_far)],
    );
    assert!(rx0_far >= 2.0 * rx0_near, "RX0: {rx0_far} m far from the plane against {rx0_near} m near it");
    // Measured over 5 seeds at 1 and 3 at 2 threads: far / near 2.58-3.28, RX0 / RX1 far 1.80-2.53.
    assert!(rx0_far >= 1.4 * rx1_far, "far from the plane: RX0 {rx0_far} m against RX1 {rx1_far} m");
}
