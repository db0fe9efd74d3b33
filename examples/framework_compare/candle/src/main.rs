// Small U-Net + one Uformer-style LeWin (8x8 window MSA) block, candle 0.11 CPU.
use candle_core::{DType, Device, Module, Result, Tensor, Var, D};
use candle_nn::{
    conv2d, conv_transpose2d, linear, AdamW, Conv2d, Conv2dConfig, ConvTranspose2d,
    ConvTranspose2dConfig, Linear, Optimizer, ParamsAdamW, VarBuilder, VarMap,
};
use std::time::Instant;

// ---------- deterministic host-side PRNG (same generator used in the burn project) ----------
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
    // target = horizontal 3-tap box blur of the input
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

fn conv3(i: usize, o: usize, vb: VarBuilder) -> Result<Conv2d> {
    conv2d(i, o, 3, Conv2dConfig { padding: 1, ..Default::default() }, vb)
}
fn conv_down(i: usize, o: usize, vb: VarBuilder) -> Result<Conv2d> {
    conv2d(i, o, 2, Conv2dConfig { stride: 2, ..Default::default() }, vb)
}
fn conv_up(i: usize, o: usize, vb: VarBuilder) -> Result<ConvTranspose2d> {
    conv_transpose2d(i, o, 2, ConvTranspose2dConfig { stride: 2, ..Default::default() }, vb)
}

// LayerNorm over the last dim. NOTE: candle_nn::LayerNorm::forward uses a fused custom op
// (apply_op3_no_bwd) for contiguous input, which silently cuts the gradient; so we compose it.
struct Ln { w: Tensor, b: Tensor }
impl Ln {
    fn new(c: usize, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            w: vb.get_with_hints(c, "weight", candle_nn::Init::Const(1.0))?,
            b: vb.get_with_hints(c, "bias", candle_nn::Init::Const(0.0))?,
        })
    }
    fn forward(&self, x: &Tensor, fused: bool) -> Result<Tensor> {
        if fused {
            candle_nn::ops::layer_norm(x, &self.w, &self.b, 1e-5)
        } else {
            candle_nn::ops::layer_norm_slow(x, &self.w, &self.b, 1e-5)
        }
    }
}

struct LeWin { ln1: Ln, qkv: Linear, proj: Linear, ln2: Ln, fc1: Linear, fc2: Linear, heads: usize }
impl LeWin {
    fn new(c: usize, heads: usize, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            ln1: Ln::new(c, vb.pp("ln1"))?,
            qkv: linear(c, 3 * c, vb.pp("qkv"))?,
            proj: linear(c, c, vb.pp("proj"))?,
            ln2: Ln::new(c, vb.pp("ln2"))?,
            fc1: linear(c, 2 * c, vb.pp("fc1"))?,
            fc2: linear(2 * c, c, vb.pp("fc2"))?,
            heads,
        })
    }
    fn forward(&self, x: &Tensor, fused: bool) -> Result<Tensor> {
        let (n, c, h, w) = x.dims4()?;
        let ws = 8;
        let (nh, nw) = (h / ws, w / ws);
        let b = n * nh * nw;
        // N C H W -> N nh 8 nw 8 C... -> (B, 64, C)
        let t = x
            .reshape((n, c, nh, ws, nw, ws))?
            .permute((0, 2, 4, 3, 5, 1))?
            .contiguous()?
            .reshape((b, ws * ws, c))?;
        let hd = c / self.heads;
        let qkv = self
            .qkv
            .forward(&self.ln1.forward(&t, fused)?)?
            .reshape((b, ws * ws, 3, self.heads, hd))?
            .permute((2, 0, 3, 1, 4))?; // 3, B, heads, 64, hd
        let q = qkv.get(0)?.contiguous()?;
        let k = qkv.get(1)?.contiguous()?;
        let v = qkv.get(2)?.contiguous()?;
        let att = (q.matmul(&k.t()?.contiguous()?)? / (hd as f64).sqrt())?;
        let att = if fused {
            candle_nn::ops::softmax_last_dim(&att)? // no backward
        } else {
            candle_nn::ops::softmax(&att, D::Minus1)?
        };
        let o = att.matmul(&v)?.transpose(1, 2)?.contiguous()?.reshape((b, ws * ws, c))?;
        let t = (t + self.proj.forward(&o)?)?;
        let m = self.fc2.forward(&self.fc1.forward(&self.ln2.forward(&t, fused)?)?.gelu_erf()?)?;
        let t = (t + m)?;
        t.reshape((n, nh, nw, ws, ws, c))?
            .permute((0, 5, 1, 3, 2, 4))?
            .contiguous()?
            .reshape((n, c, h, w))
    }
}

struct Net {
    e1a: Conv2d, e1b: Conv2d, d1: Conv2d, e2a: Conv2d, e2b: Conv2d, d2: Conv2d, bn: Conv2d,
    attn: Option<LeWin>, u2: ConvTranspose2d, c2a: Conv2d, c2b: Conv2d, u1: ConvTranspose2d,
    c1a: Conv2d, c1b: Conv2d, out: Conv2d,
}
impl Net {
    fn new(c: usize, with_attn: bool, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            e1a: conv3(3, c, vb.pp("e1a"))?,
            e1b: conv3(c, c, vb.pp("e1b"))?,
            d1: conv_down(c, 2 * c, vb.pp("d1"))?,
            e2a: conv3(2 * c, 2 * c, vb.pp("e2a"))?,
            e2b: conv3(2 * c, 2 * c, vb.pp("e2b"))?,
            d2: conv_down(2 * c, 4 * c, vb.pp("d2"))?,
            bn: conv3(4 * c, 4 * c, vb.pp("bn"))?,
            attn: if with_attn { Some(LeWin::new(4 * c, 2, vb.pp("attn"))?) } else { None },
            u2: conv_up(4 * c, 2 * c, vb.pp("u2"))?,
            c2a: conv3(4 * c, 2 * c, vb.pp("c2a"))?,
            c2b: conv3(2 * c, 2 * c, vb.pp("c2b"))?,
            u1: conv_up(2 * c, c, vb.pp("u1"))?,
            c1a: conv3(2 * c, c, vb.pp("c1a"))?,
            c1b: conv3(c, c, vb.pp("c1b"))?,
            out: conv3(c, 3, vb.pp("out"))?,
        })
    }
    fn forward(&self, x: &Tensor, fused: bool) -> Result<Tensor> {
        let g = |m: &Conv2d, t: &Tensor| m.forward(t)?.gelu_erf();
        let e1 = g(&self.e1b, &g(&self.e1a, x)?)?;
        let e2 = self.d1.forward(&e1)?;
        let e2 = g(&self.e2b, &g(&self.e2a, &e2)?)?;
        let mut b = g(&self.bn, &self.d2.forward(&e2)?)?;
        if let Some(a) = &self.attn {
            b = a.forward(&b, fused)?;
        }
        let u2 = Tensor::cat(&[&self.u2.forward(&b)?, &e2], 1)?;
        let d2 = g(&self.c2b, &g(&self.c2a, &u2)?)?;
        let u1 = Tensor::cat(&[&self.u1.forward(&d2)?, &e1], 1)?;
        let d1 = g(&self.c1b, &g(&self.c1a, &u1)?)?;
        x + self.out.forward(&d1)?
    }
}

// Deterministic re-init: candle's CPU device cannot be seeded (set_seed bails), so every
// variable is overwritten from a SplitMix stream in sorted-name order.
fn seeded_init(vm: &VarMap, seed: u64) -> Result<()> {
    let data = vm.data().lock().unwrap();
    let mut names: Vec<&String> = data.keys().collect();
    names.sort();
    let mut r = SplitMix(seed);
    for name in names {
        let var = &data[name];
        let shape = var.dims().to_vec();
        if name.contains("ln") { continue; } // keep LN weight=1, bias=0
        let n: usize = shape.iter().product();
        // same distribution as burn's default (KaimingUniform, gain 1/sqrt 3): U(-1/sqrt(fan_in), +),
        // biases use the fan_in of their layer's weight
        let t = {
            let wshape = if name.ends_with("bias") {
                data[&name.replace("bias", "weight")].dims().to_vec()
            } else { shape.clone() };
            let fan_in: usize = wshape[1..].iter().product();
            let bound = 1.0 / (fan_in as f32).sqrt();
            let v: Vec<f32> = (0..n).map(|_| (r.f32() * 2.0 - 1.0) * bound).collect();
            Tensor::from_vec(v, shape.as_slice(), &Device::Cpu)?
        };
        var.set(&t)?;
    }
    Ok(())
}

fn build(c: usize, attn: bool) -> Result<(VarMap, Net)> {
    let vm = VarMap::new();
    let vb = VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu);
    let net = Net::new(c, attn, vb)?;
    seeded_init(&vm, 42)?;
    Ok((vm, net))
}
fn nparams(vm: &VarMap) -> usize {
    vm.all_vars().iter().map(|v| v.elem_count()).sum()
}
fn threads() -> String {
    std::fs::read_to_string("/proc/self/status").unwrap().lines()
        .find(|l| l.starts_with("Threads:")).unwrap().to_string()
}
fn median(v: &mut Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() -> Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let mode = a.get(1).map(|s| s.as_str()).unwrap_or("params");
    let arg = |i: usize, d: usize| a.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    eprintln!("candle get_num_threads() = {}", candle_core::utils::get_num_threads());
    match mode {
        "params" => {
            for c in [12, 24] {
                let (vm, _) = build(c, true)?;
                let (vm2, _) = build(c, false)?;
                println!("c={c}: params with attention = {}, plain U-Net = {}", nparams(&vm), nparams(&vm2));
            }
        }
        "train" => {
            // train C N H STEPS WARMUP
            let (c, n, h, steps, warm) = (arg(2, 12), arg(3, 4), arg(4, 128), arg(5, 5), arg(6, 2));
            let (vm, net) = build(c, true)?;
            let (x, t) = make_data(7, n, h, h);
            let x = Tensor::from_vec(x, (n, 3, h, h), &Device::Cpu)?;
            let t = Tensor::from_vec(t, (n, 3, h, h), &Device::Cpu)?;
            let mut opt = AdamW::new(vm.all_vars(), ParamsAdamW {
                lr: 2e-4, beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay: 0.0 })?;
            let mut times = vec![];
            for s in 0..warm + steps {
                let t0 = Instant::now();
                let y = net.forward(&x, false)?;
                let loss = (y - &t)?.abs()?.mean_all()?;
                opt.backward_step(&loss)?;
                let l = loss.to_scalar::<f32>()?;
                let dt = t0.elapsed().as_secs_f64();
                println!("step {s} loss {l:.8} bits {:08x} time {dt:.4}s", l.to_bits());
                if s >= warm { times.push(dt); }
            }
            println!("c={c} batch {n}x3x{h}x{h}: median step {:.4}s over {} steps; {}", median(&mut times), steps, threads());
        }
        "gradcheck" => {
            // does the fused LN / softmax drop gradients?
            let (vm, net) = build(12, true)?;
            let (x, t) = make_data(7, 1, 64, 64);
            let x = Tensor::from_vec(x, (1, 3, 64, 64), &Device::Cpu)?;
            let t = Tensor::from_vec(t, (1, 3, 64, 64), &Device::Cpu)?;
            let data = vm.data().lock().unwrap();
            for fused in [false, true] {
                let loss = (net.forward(&x, fused)? - &t)?.abs()?.mean_all()?;
                let g = loss.backward()?;
                for name in ["attn.ln1.weight", "attn.qkv.weight", "e1a.weight"] {
                    let v: &Var = &data[name];
                    match g.get(v.as_tensor()) {
                        Some(gt) => println!("fused={fused} {name}: grad |sum| = {:.6e}", gt.abs()?.sum_all()?.to_scalar::<f32>()?),
                        None => println!("fused={fused} {name}: NO GRADIENT"),
                    }
                }
            }
        }
        "infer" => {
            // infer REPS : 1x3x540x540, zero-padded right/bottom to 544 (multiple of 32), cropped back
            let reps = arg(2, 5);
            let (vm, net) = build(12, true)?;
            let (x, _) = make_data(11, 1, 540, 540);
            let x = Tensor::from_vec(x, (1, 3, 540, 540), &Device::Cpu)?;
            let run = |net: &Net| -> Result<Tensor> {
                let xp = x.pad_with_zeros(2, 0, 4)?.pad_with_zeros(3, 0, 4)?;
                net.forward(&xp, true)?.narrow(2, 0, 540)?.narrow(3, 0, 540)
            };
            let mut times = vec![];
            let mut y0 = None;
            for i in 0..reps + 1 {
                let t0 = Instant::now();
                let y = run(&net)?;
                let _ = y.sum_all()?.to_scalar::<f32>()?;
                let dt = t0.elapsed().as_secs_f64();
                println!("infer run {i}: {dt:.4}s");
                if i > 0 { times.push(dt); }
                y0 = Some(y);
            }
            println!("inference 1x3x540x540 (pad->544) median {:.4}s over {reps} runs (after 1 warm-up)", median(&mut times));
            let y0 = y0.unwrap();
            // fused (inference) vs composed LN/softmax agree?
            let ys = net.forward(&x.pad_with_zeros(2, 0, 4)?.pad_with_zeros(3, 0, 4)?, false)?.narrow(2, 0, 540)?.narrow(3, 0, 540)?;
            println!("max |fused - composed| = {:e}", (&y0 - &ys)?.abs()?.max_all()?.to_scalar::<f32>()?);
            // save / reload
            vm.save("./candle_weights.safetensors")?;
            let (mut vm2, net2) = build(12, true)?;
            seeded_init(&vm2, 999)?; // scramble first so a no-op load would be visible
            vm2.load("./candle_weights.safetensors")?;
            let y1 = run(&net2)?;
            let a0: Vec<f32> = y0.flatten_all()?.to_vec1()?;
            let a1: Vec<f32> = y1.flatten_all()?.to_vec1()?;
            let same = a0.iter().zip(&a1).all(|(p, q)| p.to_bits() == q.to_bits());
            println!("reload bit-identical outputs: {same}; file size {} bytes",
                std::fs::metadata("./candle_weights.safetensors").unwrap().len());
            println!("{}", threads());
        }
        _ => panic!("modes: params | train C N H STEPS WARMUP | gradcheck | infer REPS"),
    }
    Ok(())
}
