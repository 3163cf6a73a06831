//! The three backbones at their default sizes: parameter count and the boundary condition.

use skysense_learn::rng::NoiseRng;
use skysense_learn::{BackboneKind, ConsistencyModel, CoordNormalizer, SkySenseConfig};
use tch::{Device, Tensor};

use crate::util::{max_abs_diff, torch_threads, CPU};

fn default_model(kind: BackboneKind) -> ConsistencyModel {
    torch_threads();
    let mut cfg = SkySenseConfig::default();
    cfg.backbone.kind = kind;
    ConsistencyModel::new(&cfg, CoordNormalizer::IDENTITY).unwrap()
}

#[test]
fn default_backbones_have_about_1_9_m_parameters() {
    for kind in BackboneKind::ALL {
        let n = default_model(kind).parameter_count().backbone;
        println!("{kind:?} backbone: {n} parameters");
        assert!((1_800_000..=2_000_000).contains(&n), "{kind:?}: {n}");
    }
    // MLP by hand, width w = 552, input 3 + 64 (t-embedding) + 64 (z) = 131:
    // input (131 + 1) w, 3 blocks of LayerNorm 2w + two Linear w (w + 1), final LayerNorm 2w,
    // output (w + 1) 3.
    let w = 552;
    let by_hand = 132 * w + 3 * (2 * w + 2 * w * (w + 1)) + 2 * w + (w + 1) * 3;
    assert_eq!(default_model(BackboneKind::Mlp).parameter_count().backbone, by_hand);
}

#[test]
fn boundary_condition_holds_for_every_backbone() {
    let mut rng = NoiseRng::new(3);
    for kind in BackboneKind::ALL {
        let model = default_model(kind);
        let cfg = &model.config().consistency;
        let x = rng.normal(&[64, 3], Device::Cpu) * 5.0;
        let z = rng.normal(&[64, model.config().encoder.latent_dim], Device::Cpu);
        let at_min = Tensor::full([64, 1], cfg.sigma_min, CPU);
        let out = tch::no_grad(|| model.net().forward(&x, &at_min, &z));
        assert!(max_abs_diff(&out, &x) <= 1e-6, "{kind:?}: F(x, sigma_min) != x");
        // Away from sigma_min the network does act (the test above is not vacuous).
        let at_max = Tensor::full([64, 1], cfg.sigma_max, CPU);
        let moved = tch::no_grad(|| model.net().forward(&x, &at_max, &z));
        assert!(max_abs_diff(&moved, &x) > 1e-2, "{kind:?}: F(x, sigma_max) == x");
    }
}
