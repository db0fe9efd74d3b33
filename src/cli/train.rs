//! `metafab train RECIPE [--stage prior|data] [--pairs DIR] [--steps N] [--seed S]`: the
//! learned restorer, trained by the seed's two stages. `prior` renders dead-leaves scenes and
//! the shipped photograph over the whole field through `DIR/backsim/` (cached in
//! `DIR/learned/frames/`) and trains from the seed into `DIR/learned/prior/`; `data` trains on
//! a folder of measured (or twin) pairs into `DIR/learned/data/`, from the prior's weights
//! (`--init`, or `--scratch` for none: the ablation "stage 2 only"). Checkpoints every
//! `--checkpoint-every` steps; a run started again with the same options resumes.
//! Needs the `learned` feature (`cargo build --release --features learned`).

use super::Global;
use metafab::{Error, Result};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recipe file.
    #[arg(default_value = "layouts/fisheye140.toml")]
    recipe: PathBuf,
    /// prior (rendered frames from the masks' PSF bank) or data (measured or twin pairs).
    #[arg(long, default_value = "prior")]
    stage: String,
    /// The pairs folder (stage data): pairs.json, a white field, captures and truths.
    #[arg(long)]
    pairs: Option<PathBuf>,
    /// Training steps in all (a resumed run goes on to this count).
    #[arg(long, default_value_t = 2000)]
    steps: usize,
    /// Seed of the initial weights and of every batch.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Samples per step.
    #[arg(long, default_value_t = 4)]
    batch: usize,
    /// Patch side (pixels, a multiple of 32).
    #[arg(long, default_value_t = 128)]
    patch: usize,
    /// Adam's learning rate.
    #[arg(long, default_value_t = 2e-4)]
    lr: f64,
    /// Channels at full resolution.
    #[arg(long, default_value_t = 12)]
    width: usize,
    /// The plain U-Net (no attention block): the seed's ablation.
    #[arg(long)]
    plain: bool,
    /// Dead-leaves scenes for stage prior (beside the shipped photograph).
    #[arg(long, default_value_t = 24)]
    frames: usize,
    /// Weights to start from (stage data: default the prior's; stage prior: default none, the
    /// seed's initialisation).
    #[arg(long)]
    init: Option<PathBuf>,
    /// Stage data from random weights (the ablation "stage 2 only").
    #[arg(long)]
    scratch: bool,
    /// Steps between checkpoints.
    #[arg(long, default_value_t = 100)]
    checkpoint_every: usize,
    /// The network's input through the Wiener preconditioner (the on-axis kernel's Wiener
    /// deconvolution, kept beside the weights): the run folders get `_wiener`. Stage data
    /// from weights that were trained so takes their filter without it.
    #[arg(long)]
    wiener: bool,
    /// Weight w of the structural term of the loss: Charbonnier + w (1 - SSIM).
    #[arg(long, default_value_t = 0.0)]
    ssim_weight: f64,
    /// Recipe output folder (default `out/<recipe stem>/`); reads `DIR/backsim/`.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[cfg(not(feature = "learned"))]
pub fn run(_global: &Global, _a: Args) -> Result<()> {
    Err(Error::input(
        "metafab train",
        "feature",
        "this metafab was built without the learned restorer (allowed: a build with `cargo build --release --features learned`)",
    ))
}

#[cfg(feature = "learned")]
pub fn run(global: &Global, a: Args) -> Result<()> {
    use metafab::learned::net::NetConfig;
    use metafab::learned::precondition::Precondition;
    use metafab::learned::scenes::DeadLeaves;
    use metafab::learned::train::{train_with, Data, TrainOptions};
    use metafab::learned::{frames, pairs};
    use metafab::progress::Progress;
    use metafab::render::bank::Bank;
    use metafab::render::model::{self, ModelOptions};
    use metafab::render::RenderOptions;
    use metafab::restore::predict::{load_scene, SceneSpec};
    use std::fmt::Write as _;

    let loaded = metafab::recipe::load(&a.recipe)?;
    let dir = a
        .out
        .clone()
        .unwrap_or_else(|| super::default_out_dir(&loaded));
    let net = NetConfig {
        width: a.width,
        attention: !a.plain,
    };
    if !(a.ssim_weight.is_finite() && (0.0..=10.0).contains(&a.ssim_weight)) {
        return Err(Error::input(
            "--ssim-weight",
            a.ssim_weight.to_string(),
            "allowed: 0 to 10",
        ));
    }
    if !(4..=64).contains(&a.width) {
        return Err(Error::input(
            "--width",
            a.width.to_string(),
            "allowed: 4 to 64 channels",
        ));
    }
    let mut o = TrainOptions {
        net,
        steps: a.steps,
        batch: a.batch,
        patch: a.patch,
        lr: a.lr,
        seed: a.seed,
        checkpoint_every: a.checkpoint_every,
        ssim_weight: a.ssim_weight,
        ..TrainOptions::default()
    };
    let learned = dir.join("learned");
    // The shipped photograph over the recipe's field as far as the bank reaches: it fixes
    // the extent of every stage-prior scene (and the field a scratch run's filter is made
    // for).
    let photo = |bank: &Bank| {
        let half_fov = loaded
            .recipe
            .system
            .optics
            .half_fov_deg
            .min(bank.fields_deg.last().copied().unwrap_or(0.0));
        load_scene(
            &SceneSpec {
                name: "photo:astronaut".into(),
                extent_deg: None,
            },
            512,
            half_fov,
        )
    };
    let suffix = format!(
        "{}{}",
        if a.plain { "_plain" } else { "" },
        if a.wiener { "_wiener" } else { "" }
    );
    let p = Progress::bar(0, "train", global.quiet || global.json);
    let rep = match a.stage.as_str() {
        "prior" => {
            let bank = Bank::load(&dir.join("backsim"))?;
            let _lock = metafab::io::DirLock::acquire(&dir)?;
            let sys = &loaded.recipe.system;
            let ro = RenderOptions {
                pixel_um: sys.sensor.pixel_pitch_um,
                ..RenderOptions::default()
            };
            // Every scene over the whole field: the photograph fixes the extent, the dead
            // leaves take the same.
            let photo = photo(&bank)?;
            let mut scenes = vec![photo.clone()];
            let dl = DeadLeaves::default();
            for k in 1..=a.frames as u64 {
                let mut s = dl.scene(k, photo.extent);
                // Square like the photograph: the same diagonal, the same field.
                s.extent = photo.extent;
                scenes.push(s);
            }
            p.set_message("frames");
            let set = frames::build(&bank, &scenes, &ro, &learned.join("frames"), &p)?;
            let fp = metafab::io::sha256_file(&learned.join("frames").join("frames.json"))
                .unwrap_or_default();
            let pre = if a.wiener {
                let m = model::build(
                    &bank,
                    set.n,
                    ro.pixel_um,
                    scenes[0].theta_max(),
                    1.0,
                    &ModelOptions::default(),
                )?;
                let truths: Vec<_> = set.frames.iter().map(|f| &f.ideal).collect();
                Some(Precondition::from_model(
                    &m,
                    &set.sensor,
                    &truths,
                    set.n,
                    "on-axis kernels of the bank's model; noise of the render's sensor; scene spectrum fitted to the frames' ideal images",
                )?)
            } else {
                None
            };
            o.precondition = pre.is_some();
            train_with(
                &Data::Frames(&set),
                pre.as_ref(),
                &fp,
                &o,
                &learned.join(format!("prior{suffix}")),
                a.init.as_deref(),
                &p,
            )?
        }
        "data" => {
            let Some(pd) = &a.pairs else {
                return Err(Error::input(
                    "--pairs",
                    "missing",
                    "allowed: stage data needs --pairs DIR (pairs.json, white field, captures, truths)",
                ));
            };
            let set = pairs::load(pd)?;
            let mut fp = metafab::io::sha256_file(&pd.join("pairs.json")).unwrap_or_default();
            for q in &set.pairs {
                fp.push_str(&metafab::io::sha256_file(&q.capture).unwrap_or_default());
            }
            let fp = metafab::io::sha256_hex(fp.as_bytes());
            let init = if a.scratch {
                None
            } else {
                Some(
                    a.init
                        .clone()
                        .unwrap_or_else(|| learned.join(format!("prior{suffix}")).join("weights.bpk")),
                )
            };
            // The filter: the init's when it was trained with one; for a run from scratch,
            // made from the nominal bank as stage prior makes it.
            let init_pre = match &init {
                Some(w) => {
                    let d = w.parent().unwrap_or(std::path::Path::new("."));
                    let st: Option<metafab::learned::train::State> =
                        std::fs::read_to_string(d.join("state.json"))
                            .ok()
                            .and_then(|t| serde_json::from_str(&t).ok());
                    if st.is_some_and(|s| s.options.precondition) {
                        Some(Precondition::load(d)?)
                    } else {
                        None
                    }
                }
                None => None,
            };
            let pre = match (init_pre, a.wiener, a.scratch) {
                (Some(p), _, _) => Some(p),
                (None, true, false) => {
                    return Err(Error::input(
                        "--wiener",
                        "stage data",
                        "the initial weights were trained without the preconditioner (allowed: --wiener with weights a --wiener prior run made, or with --scratch)",
                    ))
                }
                (None, true, true) => {
                    let bank = Bank::load(&dir.join("backsim"))?;
                    let sys = &loaded.recipe.system;
                    let photo = photo(&bank)?;
                    let m = model::build(
                        &bank,
                        set.n,
                        sys.sensor.pixel_pitch_um,
                        photo.theta_max(),
                        1.0,
                        &ModelOptions::default(),
                    )?;
                    let truths: Vec<_> = set.pairs.iter().map(|q| &q.truth).collect();
                    let sensor = metafab::render::sensor::SensorOptions {
                        bits: set.bits,
                        ..Default::default()
                    };
                    Some(Precondition::from_model(
                        &m,
                        &sensor,
                        &truths,
                        set.n,
                        "on-axis kernels of the nominal bank's model; noise of the default sensor at the pairs' bits; scene spectrum fitted to the pairs' truths",
                    )?)
                }
                (None, false, _) => None,
            };
            o.precondition = pre.is_some();
            let _lock = metafab::io::DirLock::acquire(&dir)?;
            let run = if a.scratch { "data_scratch" } else { "data" };
            let suffix = if pre.is_some() && !a.wiener {
                format!("{suffix}_wiener")
            } else {
                suffix.clone()
            };
            train_with(
                &Data::Pairs(&set),
                pre.as_ref(),
                &fp,
                &o,
                &learned.join(format!("{run}{suffix}")),
                init.as_deref(),
                &p,
            )?
        }
        s => {
            return Err(Error::input(
                "--stage",
                s,
                "allowed: prior (frames rendered from the masks' PSF bank) or data (measured or twin pairs)",
            ))
        }
    };
    p.finish();
    let mut text = String::new();
    if global.json {
        text = serde_json::to_string_pretty(&rep).expect("json");
        text.push('\n');
    } else {
        let last = rep.state.losses.last().map_or(f32::NAN, |l| l.1);
        let _ = writeln!(
            text,
            "{}\n  steps {} (resumed from {}), loss {last:.5}, {} parameters, {:.1} s this run",
            rep.weights.display(),
            rep.state.step,
            rep.resumed_from
                .map_or("none".to_string(), |s| s.to_string()),
            rep.parameters,
            rep.seconds_this_run
        );
    }
    out!("{text}");
    Ok(())
}
