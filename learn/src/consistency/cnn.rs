//! CNN backbone: the input vector (scaled noisy position, t-embedding and condition z) is lifted
//! to a 1-D signal [B, channels, length] by a linear map, processed by residual kernel-3
//! convolutions along that axis, flattened, and mapped to 3 outputs.

use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::Tensor;

use super::blocks::{Head, Lift, ResConv};

/// Sizes of the CNN backbone; the default has about 1.9 M parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CnnConfig {
    /// Channels of the 1-D signal.
    pub channels: i64,
    /// Length of the 1-D signal.
    pub length: i64,
    /// Number of residual convolution blocks.
    pub blocks: usize,
    /// Width of the hidden layer of the head.
    pub head_width: i64,
}

impl Default for CnnConfig {
    fn default() -> Self {
        Self { channels: 128, length: 16, blocks: 4, head_width: 576 }
    }
}

/// The CNN backbone, [B, in_dim] -> [B, 3]. Parameters: `lift`, `blocks.<i>.{conv1,conv2}`,
/// `head.{hidden,out}`.
#[derive(Debug)]
pub struct Cnn {
    lift: Lift,
    blocks: Vec<ResConv>,
    head: Head,
}

impl Cnn {
    /// Builds the backbone under `p` for inputs of `in_dim` features.
    pub fn new(p: &nn::Path, in_dim: i64, cfg: &CnnConfig) -> Self {
        let bp = p / "blocks";
        Self {
            lift: Lift::new(p / "lift", in_dim, cfg.channels, cfg.length),
            blocks: (0..cfg.blocks).map(|i| ResConv::new(&(&bp / i), cfg.channels)).collect(),
            head: Head::new(&(p / "head"), cfg.channels * cfg.length, cfg.head_width),
        }
    }
}

impl Module for Cnn {
    fn forward(&self, x: &Tensor) -> Tensor {
        let s = self.blocks.iter().fold(self.lift.forward(x), |s, b| b.forward(&s));
        self.head.forward(&s)
    }
}
