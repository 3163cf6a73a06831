//! U-Net backbone: the input vector is lifted to a 1-D signal [B, channels, length]; an encoder
//! halves the length and doubles the channels `levels` times (residual block, then a stride-2
//! convolution), a residual block works at the bottom, and a decoder mirrors the encoder
//! (transposed convolution, concatenation with the encoder's skip, kernel-3 fusion convolution,
//! residual block); a flattening head maps to 3 outputs.

use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::Tensor;

use super::blocks::{conv3, Head, Lift, ResConv};

/// Sizes of the U-Net backbone; the default has about 1.9 M parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UnetConfig {
    /// Channels at the top level (doubled at each level down).
    pub channels: i64,
    /// Length of the lifted signal; must be divisible by 2^levels.
    pub length: i64,
    /// Number of down-sampling levels.
    pub levels: usize,
    /// Width of the hidden layer of the head.
    pub head_width: i64,
}

impl Default for UnetConfig {
    fn default() -> Self {
        Self { channels: 64, length: 32, levels: 2, head_width: 320 }
    }
}

#[derive(Debug)]
struct Down {
    block: ResConv,
    down: nn::Conv1D,
}

#[derive(Debug)]
struct Up {
    up: nn::ConvTranspose1D,
    fuse: nn::Conv1D,
    block: ResConv,
}

/// The U-Net backbone, [B, in_dim] -> [B, 3]. Parameters: `lift`, `down.<i>.{block,down}`,
/// `mid`, `up.<i>.{up,fuse,block}`, `head.{hidden,out}`.
#[derive(Debug)]
pub struct Unet {
    lift: Lift,
    down: Vec<Down>,
    mid: ResConv,
    up: Vec<Up>,
    head: Head,
}

impl Unet {
    /// Builds the backbone under `p` for inputs of `in_dim` features.
    pub fn new(p: &nn::Path, in_dim: i64, cfg: &UnetConfig) -> Self {
        let ch = |level: usize| cfg.channels << level;
        let (dp, up) = (p / "down", p / "up");
        let down = (0..cfg.levels)
            .map(|i| {
                let q = &dp / i;
                let stride2 = nn::ConvConfig { stride: 2, padding: 1, ..Default::default() };
                Down {
                    block: ResConv::new(&(&q / "block"), ch(i)),
                    down: nn::conv1d(&q / "down", ch(i), ch(i + 1), 3, stride2),
                }
            })
            .collect();
        let ups = (0..cfg.levels)
            .map(|i| {
                let q = &up / i;
                let stride2 = nn::ConvTransposeConfig { stride: 2, ..Default::default() };
                Up {
                    up: nn::conv_transpose1d(&q / "up", ch(i + 1), ch(i), 2, stride2),
                    fuse: conv3(&q / "fuse", 2 * ch(i), ch(i)),
                    block: ResConv::new(&(&q / "block"), ch(i)),
                }
            })
            .collect();
        Self {
            lift: Lift::new(p / "lift", in_dim, cfg.channels, cfg.length),
            down,
            mid: ResConv::new(&(p / "mid"), ch(cfg.levels)),
            up: ups,
            head: Head::new(&(p / "head"), cfg.channels * cfg.length, cfg.head_width),
        }
    }
}

impl Module for Unet {
    fn forward(&self, x: &Tensor) -> Tensor {
        let mut s = self.lift.forward(x);
        let mut skips = Vec::with_capacity(self.down.len());
        for d in &self.down {
            let k = d.block.forward(&s);
            s = d.down.forward(&k);
            skips.push(k);
        }
        s = self.mid.forward(&s);
        for (u, k) in self.up.iter().zip(skips.iter()).rev() {
            let upsampled = u.up.forward(&s);
            s = u.block.forward(&u.fuse.forward(&Tensor::cat(&[upsampled, k.shallow_clone()], 1)));
        }
        self.head.forward(&s)
    }
}
