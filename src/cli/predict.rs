//! `metafab predict RECIPE [--scenes ...] [--methods ...] [--out DIR]`: render each scene
//! through the masks' PSF bank (`DIR/backsim/`), restore it with each method and write
//! `DIR/predict/quality.json` and `DIR/predict/<scene>/side_by_side.png`.

use super::Global;
use metafab::progress::Progress;
use metafab::render::bank::Bank;
use metafab::restore::methods::Method;
use metafab::restore::predict::{self, PredictOptions, SceneSpec};
use metafab::{Error, Result};
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recipe file.
    #[arg(default_value = "layouts/fisheye140.toml")]
    recipe: PathBuf,
    /// Scenes: builtin:NAME, photo:NAME or an image file, each optionally `@DEG` (full width
    /// in field angle; default the whole field of view at the corners); `default` (bars over
    /// the field, edge and star over 20 deg, colour bars over 40 deg) or `all` (every built-in
    /// and the photograph over the whole field).
    #[arg(long, value_delimiter = ',', default_value = "default")]
    scenes: Vec<String>,
    /// Restorers: wiener, multi-wiener, rl, tv-rl.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "wiener,multi-wiener,rl,tv-rl"
    )]
    methods: Vec<String>,
    /// Output folder (default `out/<recipe stem>/`); reads `DIR/backsim/`, writes
    /// `DIR/<into>/`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// The folder under DIR the prediction goes to.
    #[arg(long, default_value = "predict")]
    into: String,
}

/// Parse `--scenes`.
pub fn scenes(list: &[String]) -> Result<Vec<SceneSpec>> {
    let mut out = Vec::new();
    for s in list {
        match s.as_str() {
            "default" => out.extend(predict::default_scenes()),
            "all" => out.extend(predict::all_scenes()),
            _ => {
                let (name, ext) = match s.rsplit_once('@') {
                    Some((n, e)) => {
                        let d: f64 = e.parse().ok().filter(|d: &f64| d.is_finite() && *d > 0.0).ok_or_else(|| {
                            Error::input("--scenes", s.clone(), "allowed: NAME or NAME@DEG with a positive full width in degrees")
                        })?;
                        (n.to_string(), Some(d))
                    }
                    None => (s.clone(), None),
                };
                out.push(SceneSpec {
                    name,
                    extent_deg: ext,
                });
            }
        }
    }
    Ok(out)
}

pub fn run(global: &Global, a: Args) -> Result<()> {
    let loaded = metafab::recipe::load(&a.recipe)?;
    let dir = a
        .out
        .clone()
        .unwrap_or_else(|| super::default_out_dir(&loaded));
    let methods = a
        .methods
        .iter()
        .map(|m| Method::parse(m))
        .collect::<Result<Vec<_>>>()?;
    let specs = scenes(&a.scenes)?;
    let bank = Bank::load(&dir.join("backsim"))?;
    let _lock = metafab::io::DirLock::acquire(&dir)?;
    let sys = &loaded.recipe.system;
    let o = PredictOptions {
        methods,
        ..PredictOptions::for_system(sys, &bank)
    };
    let p = Progress::bar(0, "predict", global.quiet || global.json);
    if a.into.is_empty() || a.into.contains(['/', '\\']) || a.into.starts_with('.') {
        return Err(Error::input(
            "--into",
            a.into.clone(),
            "allowed: a folder name (no path separators, not starting with a dot)",
        ));
    }
    let rep = predict::run(&bank, &specs, &o, &dir.join(&a.into), &p)?;
    p.finish();
    let mut text = String::new();
    if global.json {
        text = serde_json::to_string_pretty(&rep).expect("json");
        text.push('\n');
    } else {
        let _ = writeln!(
            text,
            "{}",
            dir.join("predict").join("quality.json").display()
        );
        let _ = writeln!(text, "{}", summary(&rep));
    }
    out!("{text}");
    Ok(())
}

/// The table of a quality report.
pub fn summary(rep: &predict::QualityReport) -> String {
    let mut t = String::new();
    let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3}"));
    let g = |v: Option<[f64; 3]>| v.map_or("-".to_string(), |v| format!("{:.3}", v[1]));
    let _ = writeln!(
        t,
        "  {:<22} {:<13} {:>8} {:>6} {:>8} {:>8} {:>8} {:>8} {:>7} {:>7}",
        "scene",
        "method",
        "PSNR dB",
        "SSIM",
        "C centre",
        "C edge",
        "MTF 1/4",
        "MTF50 s",
        "dE00",
        "s"
    );
    for s in &rep.scenes {
        let rows = std::iter::once(("capture", &s.capture, s.render_seconds)).chain(
            s.methods
                .iter()
                .map(|m| (m.method.as_str(), &m.quality, m.seconds)),
        );
        for (name, q, sec) in rows {
            let _ = writeln!(
                t,
                "  {:<22} {:<13} {:>8.2} {:>6.3} {:>8} {:>8} {:>8} {:>8} {:>7} {:>7.1}",
                s.scene,
                name,
                q.psnr_db,
                q.ssim,
                g(q.contrast_centre),
                g(q.contrast_edge),
                f(q.mtf_edge_half_nyquist),
                f(q.mtf50_star_cycles_per_mm),
                f(q.delta_e00),
                sec
            );
        }
    }
    let _ = write!(t, "  {:.1} s in all (contrast: G channel)", rep.seconds);
    t
}
