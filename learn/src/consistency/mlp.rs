//! MLP backbone: an input layer, residual blocks (LayerNorm -> Linear -> GELU -> Linear, added
//! to the stream) and a linear output layer.

use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::Tensor;

/// Sizes of the MLP backbone; the default has about 1.9 M parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MlpConfig {
    /// Width of the residual stream.
    pub width: i64,
    /// Number of residual blocks.
    pub blocks: usize,
}

impl Default for MlpConfig {
    fn default() -> Self {
        Self { width: 552, blocks: 3 }
    }
}

#[derive(Debug)]
struct Block {
    norm: nn::LayerNorm,
    fc1: nn::Linear,
    fc2: nn::Linear,
}

impl Module for Block {
    fn forward(&self, x: &Tensor) -> Tensor {
        x + self.fc2.forward(&self.fc1.forward(&self.norm.forward(x)).gelu("none"))
    }
}

/// The MLP backbone, [B, in_dim] -> [B, 3]. Parameters: `input`, `blocks.<i>.{norm,fc1,fc2}`,
/// `norm`, `out`.
#[derive(Debug)]
pub struct Mlp {
    input: nn::Linear,
    blocks: Vec<Block>,
    norm: nn::LayerNorm,
    out: nn::Linear,
}

impl Mlp {
    /// Builds the backbone under `p` for inputs of `in_dim` features.
    pub fn new(p: &nn::Path, in_dim: i64, cfg: &MlpConfig) -> Self {
        let w = cfg.width;
        let bp = p / "blocks";
        let blocks = (0..cfg.blocks)
            .map(|i| {
                let q = &bp / i;
                Block {
                    norm: nn::layer_norm(&q / "norm", vec![w], Default::default()),
                    fc1: nn::linear(&q / "fc1", w, w, Default::default()),
                    fc2: nn::linear(&q / "fc2", w, w, Default::default()),
                }
            })
            .collect();
        Self {
            input: nn::linear(p / "input", in_dim, w, Default::default()),
            blocks,
            norm: nn::layer_norm(p / "norm", vec![w], Default::default()),
            out: nn::linear(p / "out", w, 3, Default::default()),
        }
    }
}

impl Module for Mlp {
    fn forward(&self, x: &Tensor) -> Tensor {
        let h = self.blocks.iter().fold(self.input.forward(x), |h, b| b.forward(&h));
        self.out.forward(&self.norm.forward(&h).gelu("none"))
    }
}
