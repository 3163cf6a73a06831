//! Checkpoints: save/load reproduces predictions, and a resumed run equals the uninterrupted
//! one bit for bit (CPU).

use skysense_learn::rng::NoiseRng;
use skysense_learn::{BackboneKind, ConsistencyModel, CoordNormalizer, DeviceChoice, SkySenseConfig};
use tch::{Device, Tensor};

use crate::util::{max_abs_diff, toy_config};

fn config(kind: BackboneKind) -> SkySenseConfig {
    let mut cfg = toy_config(kind, 6);
    cfg.train.steps = 40;
    cfg.seed = 17;
    cfg
}

fn batches() -> impl Iterator<Item = (Tensor, Tensor)> {
    let mut rng = NoiseRng::new(4);
    std::iter::repeat_with(move || {
        let h = rng.normal(&[64, 6], Device::Cpu);
        let x0 = h.narrow(1, 0, 3) * 20.0 + 3.0;
        (h, x0)
    })
}

fn normalizer() -> CoordNormalizer {
    CoordNormalizer { mean: [3.0; 3], std: [20.0; 3] }
}

#[test]
fn save_load_and_resume_give_identical_predictions() {
    let probe = [Some(NoiseRng::new(8).normal(&[32, 6], Device::Cpu))];
    for kind in BackboneKind::ALL {
        let cfg = config(kind);
        let mut straight = ConsistencyModel::new(&cfg, normalizer()).unwrap();
        straight.fit(batches()).unwrap();

        let dir = tempfile::tempdir().unwrap();
        let mut first = ConsistencyModel::new(&cfg, normalizer()).unwrap();
        let mut data = batches();
        for (h, x0) in data.by_ref().take(20) {
            first.train_step(&h, &x0).unwrap();
        }
        first.save(dir.path()).unwrap();
        let mut loaded = ConsistencyModel::load(dir.path(), DeviceChoice::Cpu).unwrap();
        assert_eq!(loaded.step(), 20);
        let a = first.predict(&probe, 2).unwrap();
        let b = loaded.predict(&probe, 2).unwrap();
        assert_eq!(max_abs_diff(&a, &b), 0.0, "{kind:?}: loaded model predicts differently");

        let mut resumed = ConsistencyModel::load(dir.path(), DeviceChoice::Cpu).unwrap();
        resumed.fit(data).unwrap();
        assert_eq!(resumed.step(), 40);
        let a = straight.predict(&probe, 2).unwrap();
        let b = resumed.predict(&probe, 2).unwrap();
        assert_eq!(max_abs_diff(&a, &b), 0.0, "{kind:?}: resumed run differs from the straight one");
        // Training moved the model (the comparison above is not between two untrained models).
        assert!(max_abs_diff(&a, &first.predict(&probe, 2).unwrap()) > 1e-3);
    }
}

#[test]
fn same_seed_same_model() {
    let cfg = config(BackboneKind::Unet);
    let probe = [Some(NoiseRng::new(8).normal(&[16, 6], Device::Cpu))];
    let mut a = ConsistencyModel::new(&cfg, normalizer()).unwrap();
    let mut b = ConsistencyModel::new(&cfg, normalizer()).unwrap();
    assert_eq!(max_abs_diff(&a.predict(&probe, 1).unwrap(), &b.predict(&probe, 1).unwrap()), 0.0);
}
