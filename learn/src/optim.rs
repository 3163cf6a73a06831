//! Adam with parameter groups and a state that checkpoints can store, so that a resumed run
//! continues exactly where the uninterrupted run would be (tch's optimizer hides its moments).

use tch::{nn, Kind, Tensor};

use crate::config::TrainConfig;
use crate::encoder::EncoderTraining;

/// Trainable variables of `vs` whose names start with `prefix`, sorted by name.
pub(crate) fn named_trainables(vs: &nn::VarStore, prefix: &str) -> Vec<(String, Tensor)> {
    let mut v: Vec<(String, Tensor)> =
        vs.variables().into_iter().filter(|(name, t)| name.starts_with(prefix) && t.requires_grad()).collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

/// Adam hyper-parameters shared by every group.
const BETA1: f64 = 0.9;
const BETA2: f64 = 0.999;
const EPS: f64 = 1e-8;

/// One named parameter with its first and second moments.
#[derive(Debug)]
struct Slot {
    name: String,
    param: Tensor,
    m: Tensor,
    v: Tensor,
    group: usize,
}

/// Adam (Kingma & Ba) over named parameters; each parameter belongs to a group with its own
/// learning rate.
#[derive(Debug)]
pub(crate) struct Adam {
    slots: Vec<Slot>,
    lrs: Vec<f64>,
    step: i64,
}

impl Adam {
    /// Groups are given as `(learning rate, named parameters)`; the names key the saved state.
    pub fn new(groups: Vec<(f64, Vec<(String, Tensor)>)>) -> Self {
        let mut slots = Vec::new();
        let mut lrs = Vec::new();
        for (group, (lr, params)) in groups.into_iter().enumerate() {
            lrs.push(lr);
            for (name, param) in params {
                let m = param.zeros_like();
                let v = param.zeros_like();
                slots.push(Slot { name, param, m, v, group });
            }
        }
        Self { slots, lrs, step: 0 }
    }

    /// The optimizer of a stage II model in `vs`: the variables under `head_prefix` at `train.lr`,
    /// and those under `encoder.` at `train.lr_encoder` (fine-tuning), at `train.lr` (scratch) or
    /// not at all (frozen).
    pub fn stage_two(vs: &nn::VarStore, head_prefix: &str, train: &TrainConfig) -> Self {
        let mut groups = vec![(train.lr, named_trainables(vs, head_prefix))];
        match train.encoder {
            EncoderTraining::FineTune => groups.push((train.lr_encoder, named_trainables(vs, "encoder."))),
            EncoderTraining::Scratch => groups.push((train.lr, named_trainables(vs, "encoder."))),
            EncoderTraining::Frozen => {}
        }
        Self::new(groups)
    }

    /// One training step on `loss` (a scalar of the parameters): clears the gradients,
    /// back-propagates and updates; returns the loss value before the update.
    pub fn minimize(&mut self, loss: &Tensor) -> f64 {
        self.zero_grad();
        loss.backward();
        self.step();
        loss.double_value(&[])
    }

    /// Clears the gradients of every parameter.
    fn zero_grad(&mut self) {
        for s in &self.slots {
            let mut g = s.param.grad();
            if g.defined() {
                let _ = g.zero_();
            }
        }
    }

    /// One Adam update from the current gradients (parameters without a gradient are skipped).
    fn step(&mut self) {
        self.step += 1;
        let bc1 = 1.0 - BETA1.powi(self.step as i32);
        let bc2 = 1.0 - BETA2.powi(self.step as i32);
        tch::no_grad(|| {
            for s in &mut self.slots {
                let g = s.param.grad();
                if !g.defined() {
                    continue;
                }
                let _ = s.m.lerp_(&g, 1.0 - BETA1);
                let _ = s.v.lerp_(&g.square(), 1.0 - BETA2);
                let denom = (&s.v / bc2).sqrt_() + EPS;
                let _ = s.param.addcdiv_(&(&s.m * (-self.lrs[s.group] / bc1)), &denom);
            }
        });
    }

    /// Moments and the step counter as named tensors (`<param>.m`, `<param>.v`, `step`).
    pub fn state(&self) -> Vec<(String, Tensor)> {
        let mut out = vec![("step".to_string(), Tensor::from_slice(&[self.step]))];
        for s in &self.slots {
            out.push((format!("{}.m", s.name), s.m.shallow_clone()));
            out.push((format!("{}.v", s.name), s.v.shallow_clone()));
        }
        out
    }

    /// Restores [`Adam::state`]; entries that are missing leave the moments at zero.
    pub fn load_state(&mut self, state: &[(String, Tensor)]) {
        let find = |key: &str| state.iter().find(|(n, _)| n == key).map(|(_, t)| t);
        if let Some(step) = find("step") {
            self.step = step.int64_value(&[0]);
        }
        tch::no_grad(|| {
            for s in &mut self.slots {
                for (suffix, dst) in [("m", &mut s.m), ("v", &mut s.v)] {
                    if let Some(src) = find(&format!("{}.{suffix}", s.name)) {
                        dst.copy_(&src.to_kind(Kind::Float).to_device(dst.device()));
                    }
                }
            }
        });
    }
}
