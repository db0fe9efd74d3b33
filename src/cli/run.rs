//! `metafab run [RECIPE] [--out DIR]`: the whole pipeline (design, layout, verify, backsim,
//! MTF regression), skipping stages whose inputs are unchanged; a summary table; exit 3 when a
//! design rule fails or the MTF regresses past tolerance.

use super::Global;
use metafab::pipeline::RunOptions;
use metafab::progress::Progress;
use metafab::{Error, Result};
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recipe file.
    #[arg(default_value = "layouts/fisheye140.toml")]
    recipe: PathBuf,
    /// Output folder (default `out/<recipe stem>/`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// MTF baseline.
    #[arg(long, default_value = "reports/mtf_baseline.json")]
    baseline: PathBuf,
    /// MTF regression tolerance (absolute).
    #[arg(long, default_value_t = 0.02)]
    tolerance: f64,
    /// Re-run every stage even if its inputs are unchanged.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    pdk: super::PdkArgs,
}

pub fn run(global: &Global, args: Args) -> Result<()> {
    // Refused before any stage runs, not at the regression after all of them.
    metafab::regress::check_tolerance(args.tolerance)?;
    let loaded = metafab::recipe::load(&args.recipe)?;
    let out = args.out.unwrap_or_else(|| super::default_out_dir(&loaded));
    let _lock = metafab::io::DirLock::acquire(&out)?;
    let quiet = global.quiet || global.json;
    let bar = move |name: &str, len: u64| Progress::bar(len, name, quiet);
    let rec = metafab::pipeline::run(
        &loaded,
        &out,
        &RunOptions {
            baseline: args.baseline,
            tolerance: args.tolerance,
            force: args.force,
            pdk_dir: args.pdk.pdk.clone(),
            library: args.pdk.library.clone(),
        },
        &bar,
    )?;
    let mut text = String::new();
    if global.json {
        text = serde_json::to_string_pretty(&rec).expect("json");
        text.push('\n');
    } else {
        let _ = writeln!(text, "{}", out.join("run.json").display());
        let _ = writeln!(
            text,
            "  {:<12} {:<8} {:>8}  {:<5} summary",
            "stage", "ran", "s", "pass"
        );
        for s in &rec.stages {
            let _ = writeln!(
                text,
                "  {:<12} {:<8} {:>8.2}  {:<5} {}",
                s.stage,
                if s.ran { "ran" } else { "skipped" },
                s.seconds,
                if s.pass { "yes" } else { "NO" },
                s.summary
            );
        }
    }
    out!("{text}");
    if rec.pass {
        Ok(())
    } else {
        let failed: Vec<&str> = rec
            .stages
            .iter()
            .filter(|s| !s.pass)
            .map(|s| s.stage.as_str())
            .collect();
        Err(Error::CheckFailed(format!(
            "run failed: {} (see {})",
            failed.join(", "),
            out.join("run.json").display()
        )))
    }
}
