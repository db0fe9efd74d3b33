//! `metafab tolerance RECIPE [--samples N] [--seed S] [--sweep-points K]`: the Monte Carlo of
//! the masks under the recipe's `[tolerance]` error model (`metafab::tolerance`), written to
//! `DIR/tolerance/` (`tolerance.json`, `tolerance.md`, the sensitivity charts). Needs the
//! nominal run in `DIR` (`metafab run RECIPE`).

use super::Global;
use metafab::progress::Progress;
use metafab::tolerance::{self, RunOptions};
use metafab::Result;
use std::path::PathBuf;
use std::time::Instant;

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
    /// Monte Carlo samples.
    #[arg(long, default_value_t = 100)]
    samples: usize,
    /// Seed of the samples.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Points per side of each one-at-a-time sweep (0: none).
    #[arg(long, default_value_t = 4)]
    sweep_points: usize,
}

pub fn run(global: &Global, a: Args) -> Result<()> {
    let t0 = Instant::now();
    let loaded = metafab::recipe::load(&a.recipe)?;
    let dir = a
        .out
        .clone()
        .unwrap_or_else(|| super::default_out_dir(&loaded));
    let pdk = a.pdk.resolve(&loaded)?;
    let r = &loaded.recipe;
    r.tolerance
        .validate(&loaded.path, r.system.optics.half_fov_deg)?;
    let _lock = metafab::io::DirLock::acquire(&dir)?;
    let p = Progress::bar(0, "tolerance", global.quiet || global.json);
    let run = RunOptions {
        samples: a.samples,
        seed: a.seed,
        sweep_points: a.sweep_points,
    };
    let rep = tolerance::run(
        &r.system,
        &r.backsim,
        &r.tolerance,
        &loaded.origin(),
        &dir,
        &pdk,
        &run,
        &p,
    )?;
    let out = tolerance::folder(&dir);
    let files = tolerance::write(&rep, &out)?;
    p.finish();
    let secs = t0.elapsed().as_secs_f64();
    if global.json {
        let v = serde_json::json!({
            "folder": out,
            "yield": rep.yield_,
            "nominal_passes": rep.nominal_passes,
            "tolerances": rep.tolerances.iter().map(|t| serde_json::json!({
                "error": t.error, "low": t.spec_low, "high": t.spec_high,
                "limited_within_range": t.spec_limited_within_range,
                "mtf_low": t.tolerance_low, "mtf_high": t.tolerance_high,
                "efficiency_low": t.efficiency_low, "efficiency_high": t.efficiency_high})).collect::<Vec<_>>(),
            "files": files,
            "seconds": secs,
        });
        outln!("{}", serde_json::to_string_pretty(&v).expect("json"));
        return Ok(());
    }
    outln!("{}", tolerance::summary(&rep));
    outln!("{} files in {} ({secs:.1} s)", files.len(), out.display());
    Ok(())
}
