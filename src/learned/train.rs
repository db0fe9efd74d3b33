//! Training: Adam on the masked Charbonnier loss sqrt((y - t)^2 + eps^2) (eps 1e-3, Uformer's),
//! plus, when asked, a structural term w (1 - SSIM) (the mix of Zhao et al. 2017, "Loss
//! functions for image restoration with neural networks": a per-pixel loss alone trades local
//! contrast for the mean),
//! over batches drawn from stage 1's frames or stage 2's pairs, checkpointed and resumable.
//!
//! Determinism: the network is initialised from the device's generator seeded by `seed` (all
//! its weights drawn at once under a process-wide lock, [`Net::seeded`], so other threads'
//! networks cannot interleave their draws), and
//! step k's batch from its own generator seeded by (seed, k), so a run killed at step k and
//! resumed from its checkpoint draws the same batches as one that was not: with the weights
//! and Adam's moments restored bit for bit, it ends with the same weights (tested).
//!
//! A folder holds one run: `weights.bpk` (burn's burnpack of the network), `optimizer.bpk`
//! (Adam's moments) and `state.json` (the options, the data's fingerprint, the step reached,
//! the loss curve), each written to a temporary file and renamed, `state.json` last: a
//! checkpoint is the state.json that names its step, and a run resumes only from one whose
//! options and data match (otherwise it starts afresh and says so). A run whose input goes
//! through the Wiener preconditioner ([`super::precondition`]) also keeps its filter there
//! (`precondition.json`), which inference applies.

use super::batch::{
    draw_pairs_with, draw_with, precondition_pairs, Batch, BatchOptions, IN_CHANNELS, OUT_CHANNELS,
};
use super::frames::FrameSet;
use super::net::{Net, NetConfig, MULTIPLE};
use super::pairs::Pairs;
use super::precondition::Precondition;
use crate::error::{Error, Result};
use crate::progress::Progress;
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Charbonnier's epsilon.
pub const EPS: f32 = 1e-3;

/// What a run trains on.
pub enum Data<'a> {
    /// Stage 1: rendered frames, noise drawn per sample.
    Frames(&'a FrameSet),
    /// Stage 2: measured or twin pairs.
    Pairs(&'a Pairs),
}

impl Data<'_> {
    /// A batch, through `pre` when given (`filtered`: the pairs' inputs through it).
    fn draw(
        &self,
        pre: Option<&Precondition>,
        filtered: Option<&[[Vec<f32>; 3]]>,
        o: &BatchOptions,
        rng: &mut rand::rngs::StdRng,
    ) -> Batch {
        match self {
            Data::Frames(f) => draw_with(f, pre, o, rng),
            Data::Pairs(p) => draw_pairs_with(p, filtered, o, rng),
        }
    }
}

/// Options of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainOptions {
    pub net: NetConfig,
    pub steps: usize,
    pub batch: usize,
    pub patch: usize,
    pub lr: f64,
    pub seed: u64,
    /// Steps between checkpoints.
    pub checkpoint_every: usize,
    pub augment: bool,
    /// The exposure range of stage 1's samples ([`BatchOptions::exposure`]).
    pub exposure: (f64, f64),
    /// The input goes through the Wiener preconditioner kept beside the weights
    /// ([`super::precondition`]; false in runs made before it existed).
    #[serde(default)]
    pub precondition: bool,
    /// Weight of the structural term: the loss is Charbonnier + `ssim_weight` x (1 - SSIM)
    /// ([`ssim_loss`]; 0 in runs made before it existed).
    #[serde(default)]
    pub ssim_weight: f64,
}

impl Default for TrainOptions {
    fn default() -> Self {
        TrainOptions {
            net: NetConfig::default(),
            steps: 2000,
            batch: 4,
            patch: 128,
            lr: 2e-4,
            seed: 1,
            checkpoint_every: 100,
            augment: true,
            exposure: (1.0, 1.0),
            precondition: false,
            ssim_weight: 0.0,
        }
    }
}

/// `state.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct State {
    pub options: TrainOptions,
    /// What the data was (the frames' or pairs' identity), so a checkpoint of other data is
    /// not resumed.
    pub data: String,
    /// The weights the run started from (`None`: initialised from the seed).
    pub init: Option<String>,
    pub step: usize,
    /// (step, loss) every `loss_every` steps.
    pub losses: Vec<(usize, f32)>,
    pub seconds: f64,
}

/// What a run did.
#[derive(Debug, Clone, Serialize)]
pub struct TrainReport {
    pub state: State,
    pub resumed_from: Option<usize>,
    pub weights: PathBuf,
    pub parameters: usize,
    pub seconds_this_run: f64,
}

/// The CPU device training and inference run on.
pub fn device() -> Device {
    Device::flex()
}

fn tensor(v: Vec<f32>, shape: [usize; 4], d: &Device) -> Tensor<4> {
    Tensor::from_data(TensorData::new(v, shape), d)
}

/// The masked Charbonnier loss, mean over the lit pixels and the three channels.
fn loss(y: Tensor<4>, t: Tensor<4>, mask: Tensor<4>) -> Tensor<1> {
    let d = y - t;
    let l = (d.clone() * d).add_scalar(EPS * EPS).sqrt() * mask.clone();
    let n = mask.sum().mul_scalar(OUT_CHANNELS as f32).add_scalar(1.0);
    l.sum() / n
}

/// SSIM's constants for a data range of 1 (Wang et al. 2004): (0.01)^2 and (0.03)^2.
const SSIM_C1: f32 = 1e-4;
const SSIM_C2: f32 = 9e-4;
/// Side of SSIM's window (uniform, Wang et al.'s 7 x 7 alternative to the 11 x 11 Gaussian:
/// it keeps the term a pair of average pools).
pub const SSIM_WINDOW: usize = 7;

/// 1 - SSIM per channel, mean over the windows that lie wholly inside the mask.
pub fn ssim_loss(y: Tensor<4>, t: Tensor<4>, mask: Tensor<4>) -> Tensor<1> {
    use burn::tensor::module::avg_pool2d;
    let o = burn::tensor::ops::AvgPoolOptions::new([SSIM_WINDOW, SSIM_WINDOW]).with_stride([1, 1]);
    let pool = |x: Tensor<4>| avg_pool2d(x, o.clone());
    let (my, mt) = (pool(y.clone()), pool(t.clone()));
    let syy = pool(y.clone() * y.clone()) - my.clone() * my.clone();
    let stt = pool(t.clone() * t.clone()) - mt.clone() * mt.clone();
    let syt = pool(y * t) - my.clone() * mt.clone();
    let num = (my.clone() * mt.clone())
        .mul_scalar(2.0)
        .add_scalar(SSIM_C1)
        * syt.mul_scalar(2.0).add_scalar(SSIM_C2);
    let den =
        (my.clone() * my + mt.clone() * mt).add_scalar(SSIM_C1) * (syy + stt).add_scalar(SSIM_C2);
    let m = pool(mask).greater_equal_elem(0.999).float();
    let n = m
        .clone()
        .sum()
        .mul_scalar(OUT_CHANNELS as f32)
        .clamp_min(1.0);
    let s = (num / den * m).sum() / n;
    s.neg().add_scalar(1.0)
}

fn rec_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::input(
        path,
        "weights",
        format!("{e} (allowed: a burnpack file of this network's shape)"),
    )
}

/// Load weights into a network of shape `cfg`: a file of another shape (width, attention, or
/// channel count) is a one-line error naming it.
pub fn load_net(path: &Path, cfg: &NetConfig, d: &Device) -> Result<Net> {
    if !path.is_file() {
        return Err(Error::input(
            path,
            "weights",
            "not found (allowed: a weights.bpk that metafab train wrote)",
        ));
    }
    let text = |e: &dyn std::fmt::Display| e.to_string().replace('\n', " ");
    Net::new(cfg, d)
        .try_load_file(path)
        .map_err(|e| rec_err(path, text(&e)))
}

/// Write a module's weights atomically.
fn save_net(net: &Net, path: &Path) -> Result<()> {
    let tmp = path.with_extension("bpk.tmp");
    net.clone()
        .save_file(&tmp)
        .map_err(|e| Error::numerical("train", format!("saving {}: {e}", tmp.display())))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// Train on `data` into `dir`, from `init` (weights to start from: stage 2 starts from stage
/// 1's) or from the seed, resuming from `dir`'s checkpoint when it matches.
pub fn train(
    data: &Data,
    fingerprint: &str,
    o: &TrainOptions,
    dir: &Path,
    init: Option<&Path>,
    progress: &Progress,
) -> Result<TrainReport> {
    train_with(data, None, fingerprint, o, dir, init, progress)
}

/// [`train`] with the input through the Wiener preconditioner `pre` (`o.precondition` must
/// say so); `pre` is written beside the weights, and a checkpoint made with another filter is
/// not resumed.
pub fn train_with(
    data: &Data,
    pre: Option<&Precondition>,
    fingerprint: &str,
    o: &TrainOptions,
    dir: &Path,
    init: Option<&Path>,
    progress: &Progress,
) -> Result<TrainReport> {
    if o.precondition != pre.is_some() {
        return Err(Error::input(
            "train options",
            format!("precondition {}", o.precondition),
            "allowed: true exactly when a preconditioner is given",
        ));
    }
    if o.patch % MULTIPLE != 0 || o.patch == 0 || o.batch == 0 || o.steps == 0 {
        return Err(Error::input(
            "train options",
            format!("patch {} batch {} steps {}", o.patch, o.batch, o.steps),
            format!("allowed: a patch a positive multiple of {MULTIPLE}, batch and steps >= 1"),
        ));
    }
    let n_data = match data {
        Data::Frames(f) => f.n,
        Data::Pairs(p) => p.n,
    };
    if o.patch > n_data {
        return Err(Error::input(
            "train options",
            format!("patch {}", o.patch),
            format!("allowed: at most the images' {n_data} pixels"),
        ));
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let t0 = Instant::now();
    let dev = device().autodiff();
    let wpath = dir.join("weights.bpk");
    let opath = dir.join("optimizer.bpk");
    let spath = dir.join("state.json");
    // The filter the checkpoint was made with, if any: a resume needs the same one.
    let same_filter = match pre {
        None => true,
        Some(p) => Precondition::load(dir).is_ok_and(|q| q.spec == p.spec),
    };
    let init_name = init.map(|p| p.display().to_string());
    let mut optim = AdamConfig::new()
        .with_beta_1(0.9)
        .with_beta_2(0.999)
        .with_epsilon(1e-8)
        .init();
    let mut net = Net::seeded(&o.net, &dev, o.seed);
    let mut state = State {
        options: o.clone(),
        data: fingerprint.to_string(),
        init: init_name.clone(),
        step: 0,
        losses: Vec::new(),
        seconds: 0.0,
    };
    let mut resumed_from = None;
    let old: Option<State> = std::fs::read_to_string(&spath)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    match old {
        Some(s)
            if s.options.net == o.net
                && s.options.batch == o.batch
                && s.options.patch == o.patch
                && s.options.lr == o.lr
                && s.options.seed == o.seed
                && s.options.augment == o.augment
                && s.options.exposure == o.exposure
                && s.options.precondition == o.precondition
                && s.options.ssim_weight == o.ssim_weight
                && same_filter
                && s.data == fingerprint
                && s.init == init_name
                && s.step <= o.steps
                && wpath.is_file()
                && opath.is_file() =>
        {
            net = load_net(&wpath, &o.net, &dev)?;
            let rec = burn::optim::OptimizerRecord::load(&opath).map_err(|e| rec_err(&opath, e))?;
            optim = optim.load_record(rec);
            resumed_from = Some(s.step);
            state = State {
                options: o.clone(),
                ..s
            };
        }
        _ => {
            if let Some(p) = init {
                net = load_net(p, &o.net, &dev)?;
            }
        }
    }
    match pre {
        Some(p) => p.save(dir)?,
        None => match std::fs::remove_file(dir.join(super::precondition::FILE)) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(Error::io(dir, e)),
            _ => {}
        },
    }
    let filtered = match (pre, data) {
        (Some(p), Data::Pairs(set)) => Some(precondition_pairs(set, p)?),
        _ => None,
    };
    let bo = BatchOptions {
        batch: o.batch,
        patch: o.patch,
        augment: o.augment,
        noise: true,
        exposure: o.exposure,
    };
    progress.set_len(o.steps as u64);
    progress.inc(state.step as u64);
    let every = (o.steps / 200).max(1);
    let save = |net: &Net,
                optim: &dyn Fn() -> burn::optim::OptimizerRecord,
                state: &State|
     -> Result<()> {
        save_net(net, &wpath)?;
        let tmp = opath.with_extension("bpk.tmp");
        optim()
            .save(&tmp)
            .map_err(|e| Error::numerical("train", format!("saving {}: {e}", tmp.display())))?;
        std::fs::rename(&tmp, &opath).map_err(|e| Error::io(&opath, e))?;
        crate::io::write_json(&spath, state)
    };
    let t_run = Instant::now();
    let start_seconds = state.seconds;
    while state.step < o.steps {
        let k = state.step;
        let mut rng = rand::rngs::StdRng::seed_from_u64(
            o.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ k as u64,
        );
        let b = data.draw(pre, filtered.as_deref(), &bo, &mut rng);
        let p = b.patch;
        let x = tensor(b.input, [b.batch, IN_CHANNELS, p, p], &dev);
        let t = tensor(b.target, [b.batch, OUT_CHANNELS, p, p], &dev);
        let m = tensor(b.mask, [b.batch, 1, p, p], &dev);
        let y = net.forward(x);
        let l = if o.ssim_weight > 0.0 {
            loss(y.clone(), t.clone(), m.clone())
                + ssim_loss(y, t, m).mul_scalar(o.ssim_weight as f32)
        } else {
            loss(y, t, m)
        };
        let grads = GradientsParams::from_grads(l.backward(), &net);
        net = optim.step(o.lr, net, grads);
        let lv: f32 = l.into_scalar();
        if !lv.is_finite() {
            return Err(Error::numerical(
                "train",
                format!("the loss is {lv} at step {k} (allowed: finite; lower the learning rate)"),
            ));
        }
        state.step += 1;
        if k % every == 0 || state.step == o.steps {
            state.losses.push((state.step, lv));
        }
        progress.set_message(&format!("loss {lv:.4}"));
        progress.inc(1);
        if state.step % o.checkpoint_every.max(1) == 0 || state.step == o.steps {
            state.seconds = start_seconds + t_run.elapsed().as_secs_f64();
            save(&net, &|| optim.to_record(), &state)?;
        }
    }
    let parameters = net.num_params();
    Ok(TrainReport {
        state,
        resumed_from,
        weights: wpath,
        parameters,
        seconds_this_run: t0.elapsed().as_secs_f64(),
    })
}
