//! `metafab twin RECIPE [--bias-nm B] [--cover-um C] [--burrs N] [--seed S]`: the digital
//! twin of the fabricated camera (`metafab::twin`): the library as fabricated (RCWA), the
//! masks back-simulated through it and a burred aperture into `DIR/twin/backsim/`, and stage
//! 2's pairs rendered with the twin's sensor into `DIR/twin/pairs/` and `DIR/twin/held_out/`,
//! every file labelled simulated. Needs the nominal run in `DIR` (`metafab run RECIPE`).

use super::Global;
use metafab::progress::Progress;
use metafab::render::bank::Bank;
use metafab::render::RenderOptions;
use metafab::twin::{self, model::TwinModel, TwinOptions};
use metafab::{Error, Result};
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recipe file.
    #[arg(default_value = "layouts/fisheye140.toml")]
    recipe: PathBuf,
    /// Recipe output folder (default `out/<recipe stem>/`), holding the nominal run.
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    pdk: super::PdkArgs,
    /// Etched minus drawn post diameter (nm).
    #[arg(long, allow_negative_numbers = true)]
    bias_nm: Option<f64>,
    /// SiO2 above the posts as fabricated (um).
    #[arg(long)]
    cover_um: Option<f64>,
    /// Burrs on the aperture's edge.
    #[arg(long)]
    burrs: Option<usize>,
    /// Seed of the burrs' placement.
    #[arg(long)]
    seed: Option<u64>,
    /// Training pairs (dead leaves).
    #[arg(long, default_value_t = 12)]
    train_pairs: usize,
    /// Held-out dead-leaves pairs (besides the bar target and the Siemens star).
    #[arg(long, default_value_t = 3)]
    held_out_pairs: usize,
}

pub fn run(global: &Global, a: Args) -> Result<()> {
    let loaded = metafab::recipe::load(&a.recipe)?;
    let dir = a
        .out
        .clone()
        .unwrap_or_else(|| super::default_out_dir(&loaded));
    let pdk = a.pdk.resolve(&loaded)?;
    let mut model = TwinModel::default();
    if let Some(b) = a.bias_nm {
        model.bias_nm = b;
    }
    if let Some(c) = a.cover_um {
        model.cover_above_posts_um = c;
    }
    if let Some(n) = a.burrs {
        if n > 360 {
            return Err(Error::input("--burrs", n.to_string(), "allowed: 0 to 360"));
        }
        model.burrs = n;
    }
    if let Some(s) = a.seed {
        model.seed = s;
    }
    for (flag, n) in [
        ("--train-pairs", a.train_pairs),
        ("--held-out-pairs", a.held_out_pairs),
    ] {
        if n > 1000 {
            return Err(Error::input(flag, n.to_string(), "allowed: 0 to 1000"));
        }
    }
    if a.train_pairs == 0 {
        return Err(Error::input("--train-pairs", "0", "allowed: 1 to 1000"));
    }
    let o = TwinOptions {
        model,
        train_pairs: a.train_pairs,
        held_out_pairs: a.held_out_pairs,
        ..TwinOptions::default()
    };
    let _lock = metafab::io::DirLock::acquire(&dir)?;
    let p = Progress::bar(0, "twin", global.quiet || global.json);
    let r = &loaded.recipe;
    let (record, bank_dir) = twin::bank(
        &r.system,
        &r.backsim,
        &loaded.origin(),
        &dir,
        &pdk,
        &o.model,
        &p,
    )?;
    let bank = Bank::load(&bank_dir)?;
    let sys = &r.system;
    let half_fov = sys
        .optics
        .half_fov_deg
        .min(bank.fields_deg.last().copied().unwrap_or(0.0));
    let ro = RenderOptions {
        pixel_um: sys.sensor.pixel_pitch_um,
        ..RenderOptions::default()
    };
    let w = twin::pairs::write(&bank, &o, &ro, half_fov, &twin::folder(&dir), &p)?;
    p.finish();
    if global.json {
        let v = serde_json::json!({
            "record": record,
            "bank": bank_dir,
            "pairs": w.train,
            "held_out": w.held_out,
            "held_out_scenes": w.held_out_scenes,
        });
        outln!("{}", serde_json::to_string_pretty(&v).expect("json"));
        return Ok(());
    }
    let mut t = String::new();
    let _ = writeln!(
        t,
        "SIMULATED digital twin: {}",
        twin::folder(&dir).display()
    );
    let _ = writeln!(
        t,
        "  aperture clear area {:.4} x the designed disc's",
        record.aperture_area_ratio
    );
    let _ = writeln!(
        t,
        "  {:>6} {:>10} {:>10} {:>8} {:>8}",
        "field", "Strehl nom", "Strehl twin", "eff nom", "eff twin"
    );
    for f in &record.figures {
        let _ = writeln!(
            t,
            "  {:>6.1} {:>10.3} {:>10.3} {:>8.3} {:>8.3}",
            f[0], f[1], f[2], f[3], f[4]
        );
    }
    let _ = writeln!(
        t,
        "  pairs: {} (train), {} (held out: {})",
        w.train.display(),
        w.held_out.display(),
        w.held_out_scenes.join(", ")
    );
    out!("{t}");
    Ok(())
}
