//! `metafab compare-quality BASELINE NEW [--tolerance T] [--out DIR]`: every predicted image
//! quality figure against a baseline (`reports/restore/quality_baseline.json` for the
//! reference lens); `compare_quality.json`; exit 3 when any regresses past T (relative).

use super::Global;
use metafab::{Error, Result};
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Baseline quality.json (e.g. reports/restore/quality_baseline.json).
    baseline: PathBuf,
    /// New quality.json (e.g. out/fisheye140/predict/quality.json).
    new: PathBuf,
    /// Relative tolerance: a figure regresses when worse than the baseline by more than this
    /// fraction of it.
    #[arg(long, default_value_t = 0.02)]
    tolerance: f64,
    /// Where compare_quality.json goes (default: beside NEW).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(global: &Global, a: Args) -> Result<()> {
    let c = metafab::restore::compare::compare(&a.baseline, &a.new, a.tolerance)?;
    let out = a
        .out
        .unwrap_or_else(|| a.new.parent().map(|p| p.to_path_buf()).unwrap_or_default());
    std::fs::create_dir_all(&out).map_err(|e| Error::io(&out, e))?;
    let path = out.join("compare_quality.json");
    metafab::io::write_json(&path, &c)?;
    let mut text = String::new();
    if global.json {
        text = serde_json::to_string_pretty(&c).expect("json");
        text.push('\n');
    } else {
        let _ = writeln!(text, "{}", path.display());
        for f in c.figures.iter().filter(|f| f.regressed) {
            let _ = writeln!(
                text,
                "  REGRESSED {} {} {}: {} -> {}",
                f.scene,
                f.method,
                f.figure,
                f.baseline,
                f.new.map_or("missing".to_string(), |v| v.to_string())
            );
        }
        let _ = writeln!(
            text,
            "  {} figures, {} regressed past tolerance {}",
            c.figures.len(),
            c.regressions,
            c.tolerance
        );
    }
    out!("{text}");
    if c.regressions > 0 {
        return Err(Error::CheckFailed(format!(
            "{} image-quality figures regressed past the tolerance {} (see {})",
            c.regressions,
            c.tolerance,
            path.display()
        )));
    }
    Ok(())
}
