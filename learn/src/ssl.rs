//! Stage I: the self-supervised temporal loss of equations (5)-(7) and the pre-training of the
//! encoder with its projector.

use tch::nn::{self, Module};
use tch::{Kind, Tensor};

use crate::config::SkySenseConfig;
use crate::encoder::{Encoder, Projector};
use crate::error::{check_shape, LearnError, Result};
use crate::optim::Adam;
use crate::progress::Progress;
use crate::rng::with_seed;

/// A stage I batch: frames of several temporally contiguous segments (flights, receivers).
#[derive(Debug)]
pub struct SslBatch {
    /// Features h, [B, d].
    pub features: Tensor,
    /// Segment id of each frame, [B] (int64); frames of different segments get P = 0.
    pub segment: Tensor,
    /// Time of each frame in snapshots (its snapshot index), [B] (int64 or float).
    pub time: Tensor,
}

/// The SSL loss of equations (5)-(7) for projections `zp` [B, p], segment ids `segment` [B]
/// and times `time` [B] (snapshots); a scalar.
///
/// Q(j|i) = softmax over k != i of cos(z'_i, z'_k) / tau (frames of every segment in the
/// denominator); P(j|i) proportional to exp(-(t_i - t_j)^2 / (2 rho_t^2)) over the other frames
/// of i's segment, 0 elsewhere; loss = mean over frames i that have a partner in their segment of
/// -sum_j P(j|i) ln Q(j|i). The prior is evaluated relative to each row's nearest partner, which
/// leaves P unchanged and keeps it defined as rho_t -> 0, where P becomes uniform over the
/// nearest partners (InfoNCE with temporal neighbours as positives).
pub fn ssl_loss(zp: &Tensor, segment: &Tensor, time: &Tensor, tau: f64, rho_t: f64) -> Tensor {
    let b = zp.size()[0];
    let dev = zp.device();
    let eye = Tensor::eye(b, (Kind::Bool, dev));
    let zn = zp / zp.norm_scalaropt_dim(2, [1], true).clamp_min(1e-12);
    let log_q =
        (zn.mm(&zn.tr()) / tau).masked_fill(&eye, f64::NEG_INFINITY).log_softmax(1, Kind::Float).masked_fill(&eye, 0.0);
    let partner = segment.unsqueeze(1).eq_tensor(&segment.unsqueeze(0)).logical_and(&eye.logical_not());
    let t = time.to_kind(Kind::Double);
    let d2 = (t.unsqueeze(1) - t.unsqueeze(0)).square().masked_fill(&partner.logical_not(), f64::INFINITY);
    let d2_min = d2.amin([1], true);
    let d2_min = d2_min.masked_fill(&d2_min.isinf(), 0.0);
    let w = ((d2 - d2_min) / (-2.0 * rho_t * rho_t)).exp().to_kind(Kind::Float);
    let w_sum = w.sum_dim_intlist(1, true, None);
    let valid = w_sum.squeeze_dim(1).gt(0.0);
    // Rows without a partner get P = 0 (not 0/0, whose NaN would poison the gradient).
    let p = &w / w_sum.clamp_min(1e-30);
    let row = -(p * log_q).sum_dim_intlist(1, false, None);
    row.masked_select(&valid).mean(None)
}

/// Encoder and projector trained by the SSL loss. Parameters: `encoder.*`, `projector.*`.
#[derive(Debug)]
pub struct SslModel {
    vs: nn::VarStore,
    encoder: Encoder,
    projector: Projector,
    opt: Adam,
    cfg: SkySenseConfig,
    step: u64,
}

impl SslModel {
    /// A freshly initialized encoder and projector (seeded by `cfg.seed`) on `cfg.device`.
    pub fn new(cfg: &SkySenseConfig) -> Result<Self> {
        cfg.validate()?;
        let vs = nn::VarStore::new(cfg.device.device());
        let (encoder, projector) = with_seed(cfg.seed, || {
            let root = vs.root();
            (Encoder::new(&(&root / "encoder"), &cfg.encoder), Projector::new(&(&root / "projector"), &cfg.encoder))
        });
        let params = crate::optim::named_trainables(&vs, "");
        let opt = Adam::new(vec![(cfg.ssl.lr, params)]);
        Ok(Self { vs, encoder, projector, opt, cfg: cfg.clone(), step: 0 })
    }

    /// The SSL loss of `batch` under the current weights, [] (with gradient).
    pub fn loss(&self, batch: &SslBatch) -> Result<Tensor> {
        check_shape("ssl features", &batch.features, &[-1, self.cfg.encoder.input_dim])?;
        let b = batch.features.size()[0];
        check_shape("ssl segment", &batch.segment, &[b])?;
        check_shape("ssl time", &batch.time, &[b])?;
        let dev = self.vs.device();
        let zp = self.projector.forward(&self.encoder.forward(&batch.features.to_device(dev).to_kind(Kind::Float)));
        let loss = ssl_loss(
            &zp,
            &batch.segment.to_device(dev),
            &batch.time.to_device(dev),
            self.cfg.ssl.tau,
            self.cfg.ssl.rho_t,
        );
        if loss.isnan().int64_value(&[]) != 0 {
            return Err(LearnError::Batch("no frame has a partner in its own segment"));
        }
        Ok(loss)
    }

    /// One Adam step on `batch`; returns the loss before the step.
    pub fn ssl_step(&mut self, batch: &SslBatch) -> Result<f64> {
        let loss = self.loss(batch)?;
        let value = self.opt.minimize(&loss);
        self.step += 1;
        Ok(value)
    }

    /// Runs at most `steps` SSL steps over `batches` (stopping early if it ends), printing
    /// progress every `ssl.log_every` steps; returns the last loss (`None` if no step ran).
    pub fn pretrain<I: IntoIterator<Item = SslBatch>>(&mut self, batches: I, steps: u64) -> Result<Option<f64>> {
        let mut progress = Progress::new("ssl", self.cfg.ssl.log_every, self.step, self.step + steps);
        progress.run(batches.into_iter().take(steps as usize), |batch| {
            let loss = self.ssl_step(&batch)?;
            Ok((self.step, loss))
        })
    }

    /// Representations z = E(h): `h` [N, d] -> [N, latent_dim], without gradient.
    pub fn encode(&self, h: &Tensor) -> Tensor {
        tch::no_grad(|| self.encoder.forward(&h.to_device(self.vs.device()).to_kind(Kind::Float)))
    }

    /// Steps taken so far.
    pub fn step(&self) -> u64 {
        self.step
    }

    /// The variables (`encoder.*`, `projector.*`).
    pub fn var_store(&self) -> &nn::VarStore {
        &self.vs
    }

    /// Saves the weights as safetensors at `path`, atomically (a previous file is replaced).
    pub fn save(&self, path: &std::path::Path) -> Result<()> {
        crate::atomic::write_file(path, |partial| {
            self.vs.save(partial).map_err(crate::checkpoint::torch_file(path.to_path_buf()))
        })
    }

    /// Loads weights saved by [`SslModel::save`] into a model built from `cfg`.
    pub fn load(path: &std::path::Path, cfg: &SkySenseConfig) -> Result<Self> {
        let mut m = Self::new(cfg)?;
        m.vs.load(path).map_err(crate::checkpoint::torch_file(path.to_path_buf()))?;
        Ok(m)
    }
}
