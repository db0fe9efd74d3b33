//! `metafab report DIR [--out FILE]`: the datasheet `report.html` of an output folder, from
//! the files the stages wrote (no stage is run). `metafab run` writes it at its end.

use super::Global;
use metafab::report::{ReportOptions, REPORT_HTML};
use metafab::{Error, Result};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Output folder of `metafab run` (for example out/fisheye140).
    dir: PathBuf,
    /// Where to write the report (default DIR/report.html).
    #[arg(long)]
    out: Option<PathBuf>,
    /// The recipe to show (default: the one DIR/run.json names, relative to this folder).
    #[arg(long)]
    recipe: Option<PathBuf>,
    /// Put this text in the header as the time written (default none: the same files give
    /// the same bytes).
    #[arg(long)]
    timestamp: Option<String>,
    /// Show the PSFs at these wavelengths only (nm, comma-separated; default every one).
    #[arg(long, value_delimiter = ',')]
    psf_wavelengths_nm: Vec<f64>,
    /// Draw the PSFs on axes in um at this wavelength (nm; default the design's).
    #[arg(long)]
    psf_map_wavelength_nm: Option<f64>,
    /// Those PSFs on a linear colour scale (default: log10, five decades below the peak).
    #[arg(long)]
    psf_linear: bool,
    /// Decades of the log scale.
    #[arg(long, default_value_t = 5.0)]
    psf_decades: f64,
}

pub fn run(global: &Global, args: Args) -> Result<()> {
    if !(args.psf_decades.is_finite() && args.psf_decades > 0.0 && args.psf_decades <= 16.0) {
        return Err(Error::input(
            "command line",
            "--psf-decades",
            format!("{} is not in (0, 16]", args.psf_decades),
        ));
    }
    // Before the lock, which would create the folder.
    if !args.dir.is_dir() {
        return Err(Error::input(
            &args.dir,
            "DIR",
            "not a folder: give an output folder of `metafab run` (for example out/fisheye140)",
        ));
    }
    let opts = ReportOptions {
        timestamp: args.timestamp,
        recipe: args.recipe,
        psf_wavelengths_nm: args.psf_wavelengths_nm,
        psf_map_wavelength_nm: args.psf_map_wavelength_nm,
        psf_log_decades: (!args.psf_linear).then_some(args.psf_decades),
        ..ReportOptions::default()
    };
    let t = std::time::Instant::now();
    let summary = match &args.out {
        // Into the folder: under its lock, like every writing command.
        None => {
            let _lock = metafab::io::DirLock::acquire(&args.dir)?;
            metafab::report::write(&args.dir, &opts)?
        }
        Some(out) => {
            if out.is_dir() {
                return Err(Error::input(
                    out,
                    "--out",
                    format!(
                        "is a folder; give a file name such as {}",
                        out.join(REPORT_HTML).display()
                    ),
                ));
            }
            let (html, mut s) = metafab::report::build(&args.dir, &opts)?;
            if let Some(p) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
                std::fs::create_dir_all(p).map_err(|e| Error::io(p, e))?;
            }
            metafab::io::write_atomic(out, html.as_bytes())?;
            s.path = out.clone();
            s
        }
    };
    if global.json {
        outln!("{}", serde_json::to_string_pretty(&summary).expect("json"));
    } else {
        outln!(
            "{}: {} bytes, {} figures, {:.2} s",
            summary.path.display(),
            summary.bytes,
            summary.figures,
            t.elapsed().as_secs_f64()
        );
        for (name, status) in &summary.checks {
            outln!("  {name:<26} {status}");
        }
        if !summary.not_run.is_empty() {
            outln!("  not run: {}", summary.not_run.join(", "));
        }
    }
    Ok(())
}
