//! Pieces shared by the convolutional backbones (CNN and U-Net): the lift of the input vector
//! to a 1-D signal, the residual convolution block, and the flattening head.

use tch::nn::{self, Module};
use tch::Tensor;

/// Linear map of the input vector [B, in_dim] to a 1-D signal [B, channels, length].
#[derive(Debug)]
pub(super) struct Lift {
    linear: nn::Linear,
    channels: i64,
    length: i64,
}

impl Lift {
    pub fn new(p: nn::Path, in_dim: i64, channels: i64, length: i64) -> Self {
        Self { linear: nn::linear(p, in_dim, channels * length, Default::default()), channels, length }
    }
}

impl Module for Lift {
    fn forward(&self, x: &Tensor) -> Tensor {
        self.linear.forward(x).view([-1, self.channels, self.length])
    }
}

/// Pre-activation residual block: x + conv2(gelu(conv1(gelu(x)))), kernel 3, same length.
#[derive(Debug)]
pub(super) struct ResConv {
    conv1: nn::Conv1D,
    conv2: nn::Conv1D,
}

/// Kernel-3 convolution that keeps the length.
pub(super) fn conv3(p: nn::Path, c_in: i64, c_out: i64) -> nn::Conv1D {
    nn::conv1d(p, c_in, c_out, 3, nn::ConvConfig { padding: 1, ..Default::default() })
}

impl ResConv {
    pub fn new(p: &nn::Path, channels: i64) -> Self {
        Self { conv1: conv3(p / "conv1", channels, channels), conv2: conv3(p / "conv2", channels, channels) }
    }
}

impl Module for ResConv {
    fn forward(&self, x: &Tensor) -> Tensor {
        x + self.conv2.forward(&self.conv1.forward(&x.gelu("none")).gelu("none"))
    }
}

/// Flatten [B, C, L] -> Linear -> GELU -> Linear -> [B, 3].
#[derive(Debug)]
pub(super) struct Head {
    hidden: nn::Linear,
    out: nn::Linear,
}

impl Head {
    pub fn new(p: &nn::Path, flat: i64, width: i64) -> Self {
        Self {
            hidden: nn::linear(p / "hidden", flat, width, Default::default()),
            out: nn::linear(p / "out", width, 3, Default::default()),
        }
    }
}

impl Module for Head {
    fn forward(&self, x: &Tensor) -> Tensor {
        self.out.forward(&self.hidden.forward(&x.gelu("none").flatten(1, -1)).gelu("none"))
    }
}
