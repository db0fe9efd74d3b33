// Small U-Net + one Uformer-style LeWin (8x8 window MSA) block, burn 0.22 CPU (flex / ndarray).
#![allow(deprecated)]
use burn::nn::conv::{Conv2d, Conv2dConfig, ConvTranspose2d, ConvTranspose2dConfig};
use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig, PaddingConfig2d};
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use burn::tensor::activation::{gelu, softmax};
use std::time::Instant;

struct SplitMix(u64);
impl SplitMix {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
    fn f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
}
fn make_data(seed: u64, n: usize, h: usize, w: usize) -> (Vec<f32>, Vec<f32>) {
    let mut r = SplitMix(seed);
    let x: Vec<f32> = (0..n * 3 * h * w).map(|_| r.f32()).collect();
    let mut t = vec![0f32; x.len()];
    for p in 0..n * 3 {
        for i in 0..h {
            for j in 0..w {
                let b = p * h * w + i * w;
                let l = x[b + j.saturating_sub(1)];
                let rr = x[b + (j + 1).min(w - 1)];
                t[b + j] = (l + x[b + j] + rr) / 3.0;
            }
        }
    }
    (x, t)
}

fn conv3(i: usize, o: usize, d: &Device) -> Conv2d {
    Conv2dConfig::new([i, o], [3, 3]).with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1)).init(d)
}
fn conv_down(i: usize, o: usize, d: &Device) -> Conv2d {
    Conv2dConfig::new([i, o], [2, 2]).with_stride([2, 2]).init(d)
}
fn conv_up(i: usize, o: usize, d: &Device) -> ConvTranspose2d {
    ConvTranspose2dConfig::new([i, o], [2, 2]).with_stride([2, 2]).init(d)
}

#[derive(Module, Debug)]
struct LeWin { ln1: LayerNorm, qkv: Linear, proj: Linear, ln2: LayerNorm, fc1: Linear, fc2: Linear }
const HEADS: usize = 2;
impl LeWin {
    fn new(c: usize, d: &Device) -> Self {
        Self {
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
        let ws = 8;
        let (nh, nw) = (h / ws, w / ws);
        let b = n * nh * nw;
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
        let q: Tensor<4> = qkv.clone().narrow(0, 0, 1).reshape([b, HEADS, ws * ws, hd]);
        let k: Tensor<4> = qkv.clone().narrow(0, 1, 1).reshape([b, HEADS, ws * ws, hd]);
        let v: Tensor<4> = qkv.narrow(0, 2, 1).reshape([b, HEADS, ws * ws, hd]);
        let att = q.matmul(k.swap_dims(2, 3)).div_scalar((hd as f32).sqrt());
        let att = softmax(att, 3);
        let o: Tensor<3> = att.matmul(v).swap_dims(1, 2).reshape([b, ws * ws, c]);
        let t = t + self.proj.forward(o);
        let m = self.fc2.forward(gelu(self.fc1.forward(self.ln2.forward(t.clone()))));
        let t = t + m;
        t.reshape([n, nh, nw, ws, ws, c]).permute([0, 5, 1, 3, 2, 4]).reshape([n, c, h, w])
    }
}

#[derive(Module, Debug)]
struct Net {
    e1a: Conv2d, e1b: Conv2d, d1: Conv2d, e2a: Conv2d, e2b: Conv2d, d2: Conv2d, bn: Conv2d,
    attn: Option<LeWin>, u2: ConvTranspose2d, c2a: Conv2d, c2b: Conv2d, u1: ConvTranspose2d,
    c1a: Conv2d, c1b: Conv2d, out: Conv2d,
}
impl Net {
    fn new(c: usize, with_attn: bool, d: &Device) -> Self {
        Self {
            e1a: conv3(3, c, d), e1b: conv3(c, c, d), d1: conv_down(c, 2 * c, d),
            e2a: conv3(2 * c, 2 * c, d), e2b: conv3(2 * c, 2 * c, d), d2: conv_down(2 * c, 4 * c, d),
            bn: conv3(4 * c, 4 * c, d),
            attn: if with_attn { Some(LeWin::new(4 * c, d)) } else { None },
            u2: conv_up(4 * c, 2 * c, d), c2a: conv3(4 * c, 2 * c, d), c2b: conv3(2 * c, 2 * c, d),
            u1: conv_up(2 * c, c, d), c1a: conv3(2 * c, c, d), c1b: conv3(c, c, d),
            out: conv3(c, 3, d),
        }
    }
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let g = |m: &Conv2d, t: Tensor<4>| gelu(m.forward(t));
        let e1 = g(&self.e1b, g(&self.e1a, x.clone()));
        let e2 = self.d1.forward(e1.clone());
        let e2 = g(&self.e2b, g(&self.e2a, e2));
        let mut b = g(&self.bn, self.d2.forward(e2.clone()));
        if let Some(a) = &self.attn {
            b = a.forward(b);
        }
        let u2 = Tensor::cat(vec![self.u2.forward(b), e2], 1);
        let d2 = g(&self.c2b, g(&self.c2a, u2));
        let u1 = Tensor::cat(vec![self.u1.forward(d2), e1], 1);
        let d1 = g(&self.c1b, g(&self.c1a, u1));
        x + self.out.forward(d1)
    }
}

fn base_device() -> (Device, String) {
    let name = std::env::var("BACKEND").unwrap_or_else(|_| "flex".into());
    let d = match name.as_str() {
        #[cfg(feature = "flex")]
        "flex" => Device::flex(),
        #[cfg(feature = "ndarray")]
        "ndarray" => Device::ndarray(),
        other => panic!("backend {other} not compiled in"),
    };
    (d, name)
}
fn threads() -> String {
    std::fs::read_to_string("/proc/self/status").unwrap().lines()
        .find(|l| l.starts_with("Threads:")).unwrap().to_string()
}
fn median(v: &mut Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}
fn tensor4(v: Vec<f32>, s: [usize; 4], d: &Device) -> Tensor<4> {
    Tensor::from_data(TensorData::new(v, s), d)
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let mode = a.get(1).map(|s| s.as_str()).unwrap_or("params");
    let arg = |i: usize, dflt: usize| a.get(i).and_then(|s| s.parse().ok()).unwrap_or(dflt);
    let (base, bname) = base_device();
    eprintln!("backend {bname}, rayon::current_num_threads()-equivalent: available_parallelism = {:?}",
        std::thread::available_parallelism());
    match mode {
        "params" => {
            for c in [12, 24] {
                let n1 = Net::new(c, true, &base).num_params();
                let n2 = Net::new(c, false, &base).num_params();
                println!("c={c}: params with attention = {n1}, plain U-Net = {n2}");
            }
        }
        "train" => {
            let (c, n, h, steps, warm) = (arg(2, 12), arg(3, 4), arg(4, 128), arg(5, 5), arg(6, 2));
            let dev = base.clone().autodiff();
            dev.seed(42);
            let mut net = Net::new(c, true, &dev);
            let (x, t) = make_data(7, n, h, h);
            let x = tensor4(x, [n, 3, h, h], &dev);
            let t = tensor4(t, [n, 3, h, h], &dev);
            let mut opt = AdamConfig::new().with_beta_1(0.9).with_beta_2(0.999).with_epsilon(1e-8).init();
            let mut times = vec![];
            for s in 0..warm + steps {
                let t0 = Instant::now();
                let y = net.forward(x.clone());
                let loss = (y - t.clone()).abs().mean();
                let grads = GradientsParams::from_grads(loss.backward(), &net);
                net = opt.step(2e-4, net, grads);
                let l: f32 = loss.into_scalar();
                let dt = t0.elapsed().as_secs_f64();
                println!("step {s} loss {l:.8} bits {:08x} time {dt:.4}s", l.to_bits());
                if s >= warm { times.push(dt); }
            }
            println!("[{bname}] c={c} batch {n}x3x{h}x{h}: median step {:.4}s over {} steps; {}", median(&mut times), steps, threads());
        }
        "infer" => {
            let reps = arg(2, 5);
            base.seed(42);
            let net = Net::new(12, true, &base);
            let (x, _) = make_data(11, 1, 540, 540);
            let x = tensor4(x, [1, 3, 540, 540], &base);
            let run = |net: &Net| -> Tensor<4> {
                let xp = x.clone().pad([(0, 4), (0, 4)], burn::tensor::ops::PadMode::Constant(0.0));
                net.forward(xp).narrow(2, 0, 540).narrow(3, 0, 540)
            };
            let mut times = vec![];
            let mut y0 = None;
            for i in 0..reps + 1 {
                let t0 = Instant::now();
                let y = run(&net);
                let _: f32 = y.clone().sum().into_scalar();
                let dt = t0.elapsed().as_secs_f64();
                println!("infer run {i}: {dt:.4}s");
                if i > 0 { times.push(dt); }
                y0 = Some(y);
            }
            println!("[{bname}] inference 1x3x540x540 (pad->544) median {:.4}s over {reps} runs (after 1 warm-up)", median(&mut times));
            let path = format!("./burn_weights_{bname}.bpk");
            net.clone().save_file(&path).expect("save");
            base.seed(999); // different init, so a no-op load would be visible
            let net2 = Net::new(12, true, &base).load_file(&path);
            let y1 = run(&net2);
            let a0 = y0.unwrap().to_data().to_vec::<f32>().unwrap();
            let a1 = y1.to_data().to_vec::<f32>().unwrap();
            let same = a0.iter().zip(&a1).all(|(p, q)| p.to_bits() == q.to_bits());
            let fresh = Net::new(12, true, &base);
            let a2 = run(&fresh).to_data().to_vec::<f32>().unwrap();
            let diff_init = a0.iter().zip(&a2).any(|(p, q)| p.to_bits() != q.to_bits());
            println!("reload bit-identical outputs: {same}; (control: fresh seed-999 net differs: {diff_init}); file {} bytes",
                std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0));
            println!("{}", threads());
        }
        _ => panic!("modes: params | train C N H STEPS WARMUP | infer REPS"),
    }
}
