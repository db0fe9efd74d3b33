//! `metafab compare-mtf BASELINE NEW [--tolerance T] [--out DIR]`: MTF differences per field and
//! wavelength, a plot, and exit 3 when any exceeds the tolerance or the two files' cases differ
//! (exit 2 for a tolerance that is not a finite number >= 0 or a file with no usable cases).

use super::Global;
use metafab::Result;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Baseline mtf.json (e.g. reports/mtf_baseline.json).
    baseline: PathBuf,
    /// New mtf.json.
    new: PathBuf,
    /// Largest allowed absolute MTF difference (a finite number >= 0).
    #[arg(long, default_value_t = 0.02)]
    tolerance: f64,
    /// Where compare_mtf.json and the plot go (default: beside NEW).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(global: &Global, args: Args) -> Result<()> {
    let out = args.out.unwrap_or_else(|| {
        args.new
            .parent()
            .map(|p| p.to_path_buf())
            .unwrap_or_default()
    });
    let res = metafab::regress::run(&args.baseline, &args.new, args.tolerance, &out);
    if let Ok(c) = &res {
        let mut text = String::new();
        if global.json {
            text = serde_json::to_string_pretty(c).expect("json");
            text.push('\n');
        } else {
            let _ = writeln!(text, "{}", out.join("compare_mtf.json").display());
            for k in &c.cases {
                let _ = writeln!(
                    text,
                    "  {:>5.1} deg {:>4.0} nm: max dMTF T {:.4} S {:.4}, dStrehl(excl post loss) {:+.4}, deff {:+.4}",
                    k.angle_deg,
                    k.wavelength_nm,
                    k.max_mtf_diff_tangential,
                    k.max_mtf_diff_sagittal,
                    k.strehl_excl_post_loss_change,
                    k.efficiency_change
                );
            }
            let _ = writeln!(
                text,
                "  worst {:.4} <= tolerance {}: pass",
                c.worst, c.tolerance
            );
        }
        out!("{text}");
    }
    res.map(|_| ())
}
