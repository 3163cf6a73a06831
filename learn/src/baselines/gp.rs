//! Exact Gaussian-process regression, one independent GP per output coordinate, in f64 on
//! libtorch: kernel k(a, b) = s_f^2 exp(-|a - b|^2 / (2 l^2)) + s_n^2 [a = b] (RBF plus white
//! noise), hyperparameters (l, s_f, s_n) per output fitted by maximizing the log marginal
//! likelihood with Adam on their logarithms, posterior by Cholesky (Rasmussen & Williams 2006,
//! algorithm 2.1).

use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

use crate::error::{check_shape, LearnError, Result};
use crate::optim::Adam;

/// Fitting settings of the GP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GpConfig {
    /// Adam steps on the log-hyperparameters.
    pub steps: usize,
    /// Adam learning rate (on log l, log s_f, log s_n).
    pub lr: f64,
    /// Initial noise std s_n as a fraction of each output's std.
    pub init_noise: f64,
    /// Hyperparameters are fitted on at most this many training points (evenly spaced subset):
    /// each Adam step costs a Cholesky of that size.
    pub fit_points: usize,
    /// The posterior conditions on at most this many points (evenly spaced subset).
    pub max_points: usize,
    /// Added to the kernel's diagonal for numerical safety (output units^2).
    pub jitter: f64,
}

impl Default for GpConfig {
    fn default() -> Self {
        Self { steps: 150, lr: 0.05, init_noise: 0.1, fit_points: 1000, max_points: 4000, jitter: 1e-8 }
    }
}

/// Hyperparameters, one entry per output coordinate: lengthscale l (input units), signal std
/// s_f and noise std s_n (output units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GpHyper {
    /// l per output.
    pub lengthscale: Vec<f64>,
    /// s_f per output.
    pub signal_std: Vec<f64>,
    /// s_n per output.
    pub noise_std: Vec<f64>,
}

impl GpHyper {
    /// The starting point of the fit for inputs `x` [n, q] and outputs `y` [n, C]: l = the median
    /// distance between inputs (of the first 512), s_f = each output's std (1 if constant),
    /// s_n = `init_noise` s_f.
    pub fn initial(x: &Tensor, y: &Tensor, init_noise: f64) -> Self {
        let x = x.to_kind(Kind::Double).narrow(0, 0, x.size()[0].min(512));
        let d = sqdist(&x, &x).sqrt();
        let n = d.size()[0];
        let off = d.masked_select(&Tensor::ones([n, n], (Kind::Bool, d.device())).triu(1));
        let median = if off.numel() > 0 { off.median().double_value(&[]) } else { 1.0 };
        let l = if median > 0.0 { median } else { 1.0 };
        let std = y.to_kind(Kind::Double).std_dim(0, false, false);
        let c = y.size()[1];
        let sf: Vec<f64> = (0..c).map(|i| std.double_value(&[i])).map(|s| if s > 0.0 { s } else { 1.0 }).collect();
        Self {
            lengthscale: vec![l; c as usize],
            noise_std: sf.iter().map(|s| s * init_noise).collect(),
            signal_std: sf,
        }
    }

    fn logs(&self, device: Device) -> [Tensor; 3] {
        let t = |v: &[f64]| Tensor::from_slice(v).log().to_device(device);
        [t(&self.lengthscale), t(&self.signal_std), t(&self.noise_std)]
    }

    fn from_logs(logs: &[Tensor; 3]) -> Self {
        let v = |t: &Tensor| Vec::<f64>::try_from(t.detach().exp().to_device(Device::Cpu)).unwrap_or_default();
        Self { lengthscale: v(&logs[0]), signal_std: v(&logs[1]), noise_std: v(&logs[2]) }
    }
}

/// Squared distances |a_i - b_j|^2, [na, q] x [nb, q] -> [na, nb].
fn sqdist(a: &Tensor, b: &Tensor) -> Tensor {
    let a2 = a.square().sum_dim_intlist(1, true, None);
    let b2 = b.square().sum_dim_intlist(1, true, None).tr();
    (a2 + b2 - a.mm(&b.tr()) * 2.0).clamp_min(0.0)
}

/// The RBF part per output from squared distances `d2` [na, nb] and log-hyperparameters
/// [C] -> [C, na, nb].
fn rbf(d2: &Tensor, log_l: &Tensor, log_sf: &Tensor) -> Tensor {
    let inv = (log_l * -2.0).exp().view([-1, 1, 1]) * -0.5;
    (log_sf * 2.0).exp().view([-1, 1, 1]) * (d2.unsqueeze(0) * inv).exp()
}

/// Cholesky factor L [C, n, n] of K + (s_n^2 + jitter) I and the log marginal likelihood [C]
/// of `y` [n, C]: -y^T K^-1 y / 2 - sum log diag L - n ln(2 pi) / 2 (differentiable in the logs).
fn factor(x: &Tensor, y: &Tensor, logs: &[Tensor; 3], jitter: f64) -> Result<(Tensor, Tensor, Tensor)> {
    let n = x.size()[0];
    let eye = Tensor::eye(n, (Kind::Double, x.device())).unsqueeze(0);
    let k = rbf(&sqdist(x, x), &logs[0], &logs[1]) + eye * ((&logs[2] * 2.0).exp() + jitter).view([-1, 1, 1]);
    let l = k.f_linalg_cholesky(false)?;
    let yc = y.tr().unsqueeze(-1); // [C, n, 1]
    let alpha = yc.f_cholesky_solve(&l, false)?;
    let fit = (&yc * &alpha).sum_dim_intlist([1i64, 2].as_slice(), false, None) * -0.5;
    let logdet = l.diagonal(0, 1, 2).log().sum_dim_intlist(1, false, None);
    let lml = fit - logdet - 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
    Ok((l, alpha, lml))
}

/// Evenly spaced row indices: all of 0..n when n <= k, else k of them.
fn evenly(n: i64, k: usize, device: Device) -> Tensor {
    let k = (k as i64).clamp(1, n.max(1));
    (Tensor::arange(k, (Kind::Int64, device)) * n).divide_scalar_mode(k, "floor")
}

/// A GP conditioned on training inputs x [n, q] and outputs y [n, C] (f64), with its
/// hyperparameters and Cholesky factors.
#[derive(Debug)]
pub struct GaussianProcess {
    x: Tensor,
    y: Tensor,
    hyper: GpHyper,
    jitter: f64,
    chol: Tensor,
    alpha: Tensor,
    lml: Tensor,
}

impl GaussianProcess {
    /// The posterior of a GP with hyperparameters `hyper` given inputs `x` [n, q] and outputs
    /// `y` [n, C] (any float kind; computed in f64); `jitter` is added to the diagonal.
    pub fn new(x: &Tensor, y: &Tensor, hyper: GpHyper, jitter: f64) -> Result<Self> {
        check_shape("gp inputs", x, &[-1, -1])?;
        check_shape("gp outputs", y, &[x.size()[0], hyper.lengthscale.len() as i64])?;
        let (x, y) = (x.to_kind(Kind::Double), y.to_kind(Kind::Double).to_device(x.device()));
        let (chol, alpha, lml) = tch::no_grad(|| factor(&x, &y, &hyper.logs(x.device()), jitter))?;
        Ok(Self { x, y, hyper, jitter, chol, alpha, lml })
    }

    /// Fits the hyperparameters to `x` [n, q], `y` [n, C] by maximizing the log marginal
    /// likelihood (summed over outputs, on `cfg.fit_points` of the points) with Adam from
    /// [`GpHyper::initial`], then conditions on at most `cfg.max_points` points.
    pub fn fit(x: &Tensor, y: &Tensor, cfg: &GpConfig) -> Result<Self> {
        check_shape("gp inputs", x, &[-1, -1])?;
        check_shape("gp outputs", y, &[x.size()[0], -1])?;
        if x.size()[0] < 2 {
            return Err(LearnError::Batch("a GP needs at least 2 training points"));
        }
        let dev = x.device();
        let (x, y) = (x.to_kind(Kind::Double), y.to_kind(Kind::Double).to_device(dev));
        let n = x.size()[0];
        let idx = evenly(n, cfg.fit_points, dev);
        let (xf, yf) = (x.index_select(0, &idx), y.index_select(0, &idx));
        let logs = GpHyper::initial(&xf, &yf, cfg.init_noise).logs(dev).map(|t| t.set_requires_grad(true));
        let named = ["log_lengthscale", "log_signal_std", "log_noise_std"]
            .iter()
            .zip(&logs)
            .map(|(n, t)| (n.to_string(), t.shallow_clone()));
        let mut opt = Adam::new(vec![(cfg.lr, named.collect())]);
        let points = xf.size()[0] as f64;
        for _ in 0..cfg.steps {
            let (_, _, lml) = factor(&xf, &yf, &logs, cfg.jitter)?;
            let loss = -lml.sum(Kind::Double) / points;
            opt.minimize(&loss);
        }
        let idx = evenly(n, cfg.max_points, dev);
        Self::new(&x.index_select(0, &idx), &y.index_select(0, &idx), GpHyper::from_logs(&logs), cfg.jitter)
    }

    /// The hyperparameters.
    pub fn hyper(&self) -> &GpHyper {
        &self.hyper
    }

    /// Log marginal likelihood of the training outputs per output coordinate, `[C]` (nats).
    pub fn log_marginal_likelihood(&self) -> Vec<f64> {
        Vec::<f64>::try_from(self.lml.to_device(Device::Cpu)).unwrap_or_default()
    }

    /// Posterior mean [m, C] and variance of the latent function (noise excluded) [m, C] at
    /// inputs `xs` [m, q] (f64).
    pub fn predict(&self, xs: &Tensor) -> Result<(Tensor, Tensor)> {
        check_shape("gp query", xs, &[-1, self.x.size()[1]])?;
        let xs = xs.to_kind(Kind::Double).to_device(self.x.device());
        let logs = self.hyper.logs(self.x.device());
        let ks = rbf(&sqdist(&xs, &self.x), &logs[0], &logs[1]); // [C, m, n]
        let mean = ks.bmm(&self.alpha).squeeze_dim(-1).tr(); // [m, C]
        let v = self.chol.f_linalg_solve_triangular(&ks.transpose(1, 2), false, true, false)?; // [C, n, m]
        let sf2 = (&logs[1] * 2.0).exp().unsqueeze(1);
        let var = (sf2 - v.square().sum_dim_intlist(1, false, None)).tr();
        Ok((mean, var))
    }

    /// Training inputs, outputs and hyperparameters as named tensors (for checkpoints).
    pub(crate) fn tensors(&self) -> Vec<(String, Tensor)> {
        let t = |v: &[f64]| Tensor::from_slice(v);
        vec![
            ("x".into(), self.x.to_device(Device::Cpu)),
            ("y".into(), self.y.to_device(Device::Cpu)),
            ("lengthscale".into(), t(&self.hyper.lengthscale)),
            ("signal_std".into(), t(&self.hyper.signal_std)),
            ("noise_std".into(), t(&self.hyper.noise_std)),
            ("jitter".into(), t(&[self.jitter])),
        ]
    }

    /// Rebuilds the GP from [`GaussianProcess::tensors`] on `device`.
    pub(crate) fn from_tensors(named: &[(String, Tensor)], device: Device) -> Result<Self> {
        let get = |key: &str| {
            named
                .iter()
                .find(|(n, _)| n == key)
                .map(|(_, t)| t.shallow_clone())
                .ok_or(LearnError::Batch("GP checkpoint lacks a tensor"))
        };
        let v = |key: &str| get(key).map(|t| Vec::<f64>::try_from(t.to_kind(Kind::Double)).unwrap_or_default());
        let hyper =
            GpHyper { lengthscale: v("lengthscale")?, signal_std: v("signal_std")?, noise_std: v("noise_std")? };
        let jitter = v("jitter")?.first().copied().unwrap_or(0.0);
        Self::new(&get("x")?.to_device(device), &get("y")?, hyper, jitter)
    }
}
