//! The network: a small U-shaped network with windowed self-attention at its coarsest level,
//! in the manner of Uformer (Wang et al. 2022, "Uformer: a general U-shaped transformer for
//! image restoration"; the seed's restorer), sized to train on two cores; and the plain U-Net
//! of the same shape without the attention, the ablation the seed also reports.
//!
//! Levels (c channels at full resolution, 2c at 1/2, 4c at 1/4):
//! * encoder: two 3 x 3 convolutions with GELU per level, a 2 x 2 stride-2 convolution down;
//! * bottleneck (1/4): a 3 x 3 convolution with GELU, then one LeWin block (the attention
//!   variant only): x + W-MSA(LN(x)), then x + MLP(LN(x)), the attention within
//!   non-overlapping 8 x 8 windows, [`HEADS`] heads, the MLP 4c -> 8c -> 4c with GELU;
//! * decoder: a 2 x 2 stride-2 transposed convolution up, concatenated with the encoder's
//!   level, two 3 x 3 convolutions with GELU;
//! * out: a 3 x 3 convolution to R, G, B, added to the input's R, G, B (the network learns the
//!   correction to the flat-fielded capture, not the image).
//!
//! Input `[batch, 5, H, W]` ([`super::batch`]: flat-fielded R, G, B and the coordinates), H and
//! W multiples of [`MULTIPLE`] (the windows at 1/4 resolution); output `[batch, 3, H, W]`.

use burn::nn::conv::{Conv2d, Conv2dConfig, ConvTranspose2d, ConvTranspose2dConfig};
use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation::{gelu, softmax};

use super::batch::{IN_CHANNELS, OUT_CHANNELS};

/// Attention heads of the LeWin block.
pub const HEADS: usize = 2;
/// Side of an attention window at the bottleneck (pixels of the 1/4 grid).
pub const WINDOW: usize = 8;
/// Image sides must be multiples of this (two halvings, then whole windows).
pub const MULTIPLE: usize = 4 * WINDOW;

/// The network's shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct NetConfig {
    /// Channels at full resolution (c).
    pub width: usize,
    /// The LeWin block at the bottleneck (false: the plain U-Net).
    pub attention: bool,
}

impl Default for NetConfig {
    fn default() -> Self {
        NetConfig {
            width: 12,
            attention: true,
        }
    }
}

fn conv3(i: usize, o: usize, d: &Device) -> Conv2d {
    Conv2dConfig::new([i, o], [3, 3])
        .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
        .init(d)
}

fn down(i: usize, o: usize, d: &Device) -> Conv2d {
    Conv2dConfig::new([i, o], [2, 2])
        .with_stride([2, 2])
        .init(d)
}

fn up(i: usize, o: usize, d: &Device) -> ConvTranspose2d {
    ConvTranspose2dConfig::new([i, o], [2, 2])
        .with_stride([2, 2])
        .init(d)
}

/// A LeWin block: windowed multi-head self-attention and an MLP, each pre-normalised and
/// residual.
#[derive(Module, Debug)]
pub struct LeWin {
    ln1: LayerNorm,
    qkv: Linear,
    proj: Linear,
    ln2: LayerNorm,
    fc1: Linear,
    fc2: Linear,
}

impl LeWin {
    fn new(c: usize, d: &Device) -> Self {
        LeWin {
            ln1: LayerNormConfig::new(c).init(d),
            qkv: LinearConfig::new(c, 3 * c).init(d),
            proj: LinearConfig::new(c, c).init(d),
            ln2: LayerNormConfig::new(c).init(d),
            fc1: LinearConfig::new(c, 2 * c).init(d),
            fc2: LinearConfig::new(2 * c, c).init(d),
        }
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let [n, c, h, w] = x.dims();
        let ws = WINDOW;
        let (nh, nw) = (h / ws, w / ws);
        let b = n * nh * nw;
        // [n, c, h, w] -> windows of tokens [n * nh * nw, ws * ws, c].
        let t: Tensor<3> = x
            .reshape([n, c, nh, ws, nw, ws])
            .permute([0, 2, 4, 3, 5, 1])
            .reshape([b, ws * ws, c]);
        let hd = c / HEADS;
        let qkv: Tensor<5> = self
            .qkv
            .forward(self.ln1.forward(t.clone()))
            .reshape([b, ws * ws, 3, HEADS, hd])
            .permute([2, 0, 3, 1, 4]);
        let part = |k: usize| -> Tensor<4> {
            qkv.clone().narrow(0, k, 1).reshape([b, HEADS, ws * ws, hd])
        };
        let (q, k, v) = (part(0), part(1), part(2));
        let att = softmax(
            q.matmul(k.swap_dims(2, 3)).div_scalar((hd as f32).sqrt()),
            3,
        );
        let o: Tensor<3> = att.matmul(v).swap_dims(1, 2).reshape([b, ws * ws, c]);
        let t = t + self.proj.forward(o);
        let t = t.clone()
            + self
                .fc2
                .forward(gelu(self.fc1.forward(self.ln2.forward(t))));
        t.reshape([n, nh, nw, ws, ws, c])
            .permute([0, 5, 1, 3, 2, 4])
            .reshape([n, c, h, w])
    }
}

/// The restorer.
#[derive(Module, Debug)]
pub struct Net {
    e1a: Conv2d,
    e1b: Conv2d,
    d1: Conv2d,
    e2a: Conv2d,
    e2b: Conv2d,
    d2: Conv2d,
    bn: Conv2d,
    attn: Option<LeWin>,
    u2: ConvTranspose2d,
    c2a: Conv2d,
    c2b: Conv2d,
    u1: ConvTranspose2d,
    c1a: Conv2d,
    c1b: Conv2d,
    out: Conv2d,
}

/// Serialises every draw from the backend's generator. burn initialises parameters lazily, at
/// first use, from one process-wide generator: two networks built on two threads (the tests
/// run in parallel) would interleave their draws, and a seeded network would depend on what
/// else ran. Holding this lock, a network is seeded, built and materialised in one piece.
static INIT: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Touches every float parameter, so its lazy initialiser runs now, in field order (the order
/// the first forward pass would use them).
struct Materialise;

impl burn::module::ModuleVisitor for Materialise {
    fn visit_float<const D: usize>(&mut self, p: &burn::module::Param<Tensor<D>>) {
        let _ = p.val();
    }
}

impl Net {
    /// A network of shape `cfg`, its weights drawn now from the backend's generator seeded by
    /// `seed`: the same weights whatever other threads do.
    pub fn seeded(cfg: &NetConfig, d: &Device, seed: u64) -> Self {
        let _g = INIT.lock().unwrap_or_else(|e| e.into_inner());
        d.seed(seed);
        let n = Self::build(cfg, d);
        n.visit(&mut Materialise);
        n
    }

    /// A network of shape `cfg`, its weights drawn now from the backend's generator in
    /// whatever state it is (for loading weights into, or a throwaway network).
    pub fn new(cfg: &NetConfig, d: &Device) -> Self {
        let _g = INIT.lock().unwrap_or_else(|e| e.into_inner());
        let n = Self::build(cfg, d);
        n.visit(&mut Materialise);
        n
    }

    fn build(cfg: &NetConfig, d: &Device) -> Self {
        let c = cfg.width;
        Net {
            e1a: conv3(IN_CHANNELS, c, d),
            e1b: conv3(c, c, d),
            d1: down(c, 2 * c, d),
            e2a: conv3(2 * c, 2 * c, d),
            e2b: conv3(2 * c, 2 * c, d),
            d2: down(2 * c, 4 * c, d),
            bn: conv3(4 * c, 4 * c, d),
            attn: cfg.attention.then(|| LeWin::new(4 * c, d)),
            u2: up(4 * c, 2 * c, d),
            c2a: conv3(4 * c, 2 * c, d),
            c2b: conv3(2 * c, 2 * c, d),
            u1: up(2 * c, c, d),
            c1a: conv3(2 * c, c, d),
            c1b: conv3(c, c, d),
            out: conv3(c, OUT_CHANNELS, d),
        }
    }

    /// The restored image of `x` (`[batch, 5, H, W]`, sides multiples of [`MULTIPLE`]).
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let g = |m: &Conv2d, t: Tensor<4>| gelu(m.forward(t));
        let rgb = x.clone().narrow(1, 0, OUT_CHANNELS);
        let e1 = g(&self.e1b, g(&self.e1a, x));
        let e2 = g(&self.e2b, g(&self.e2a, self.d1.forward(e1.clone())));
        let mut b = g(&self.bn, self.d2.forward(e2.clone()));
        if let Some(a) = &self.attn {
            b = a.forward(b);
        }
        let d2 = Tensor::cat(vec![self.u2.forward(b), e2], 1);
        let d2 = g(&self.c2b, g(&self.c2a, d2));
        let d1 = Tensor::cat(vec![self.u1.forward(d2), e1], 1);
        let d1 = g(&self.c1b, g(&self.c1a, d1));
        rgb + self.out.forward(d1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`Net::seeded`] draws every weight at once, in field order; before it, burn drew them
    /// lazily at the first forward pass. The two orders must give the same weights, or the
    /// committed weights (trained before) would no longer follow from their command and seed.
    #[test]
    fn materialising_draws_what_the_first_forward_pass_drew() {
        for attention in [true, false] {
            let cfg = NetConfig {
                width: 4,
                attention,
            };
            let d = crate::learned::train::device();
            let a = Net::seeded(&cfg, &d, 11);
            let _g = INIT.lock().unwrap();
            d.seed(11);
            let b = Net::build(&cfg, &d);
            let _ = b.forward(Tensor::zeros([1, IN_CHANNELS, 32, 32], &d));
            drop(_g);
            struct C(Vec<u32>);
            impl burn::module::ModuleVisitor for C {
                fn visit_float<const D: usize>(&mut self, p: &burn::module::Param<Tensor<D>>) {
                    let v: Vec<f32> = p.val().into_data().try_to_vec::<f32>().unwrap();
                    self.0.extend(v.iter().map(|x| x.to_bits()));
                }
            }
            let (mut ca, mut cb) = (C(vec![]), C(vec![]));
            a.visit(&mut ca);
            b.visit(&mut cb);
            assert!(ca.0.len() > 100);
            assert_eq!(ca.0, cb.0, "attention {attention}");
        }
    }
}
