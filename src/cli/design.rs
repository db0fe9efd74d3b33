//! `metafab design RECIPE [--out DIR]`: optimise the lens, write `DIR/design.json` and the
//! figures, print a summary (a table, or JSON with `--json`).

use super::Global;
use metafab::progress::Progress;
use metafab::Result;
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
}

pub fn run(global: &Global, args: Args) -> Result<()> {
    let loaded = metafab::recipe::load(&args.recipe)?;
    let out = args.out.unwrap_or_else(|| super::default_out_dir(&loaded));
    let _lock = metafab::io::DirLock::acquire(&out)?;
    let progress = Progress::bar(
        loaded.recipe.design.optimiser.max_iterations as u64,
        "design",
        global.quiet,
    );
    let r = &loaded.recipe;
    let rep = metafab::design::run(&r.system, &r.design, &loaded.origin(), &out, &progress)?;
    // Written in one piece through `out!`, which ignores a closed pipe (`| head`).
    let mut text = String::new();
    if global.json {
        text = serde_json::to_string_pretty(&rep).expect("json");
        text.push('\n');
        out!("{text}");
        return Ok(());
    }
    let _ = writeln!(text, "{}", out.join("design.json").display());
    let _ = writeln!(
        text,
        "  sensor distance {:.2} um (air gap {:.2} um), max local deflection {:.4} (limit {:.4}), aliased from r = {}",
        rep.sensor_distance_um,
        rep.air_gap_um,
        rep.max_local_deflection,
        rep.sampling.deflection_limit,
        rep.aliased_radius_um
            .map_or("none".to_string(), |r| format!("{r:.2} um")),
    );
    let _ = writeln!(
        text,
        "  NA traced {:.4} (target {}, {}), Airy radius 0.61 lambda / NA traced {:.4} um",
        rep.na_traced,
        rep.na_target,
        if rep.na_target_held {
            "held"
        } else {
            "not held: air gap fixed"
        },
        rep.airy_radius_um,
    );
    let _ = writeln!(
        text,
        "  {:>8} {:>10} {:>10} {:>16}",
        "field", "RMS (um)", "Airy (um)", "image h (um)"
    );
    for f in &rep.fields {
        let _ = writeln!(
            text,
            "  {:>8.1} {:>10.4} {:>10.4} {:>16.2}",
            f.angle_deg, f.rms_spot_um, f.airy_radius_um, f.image_height_um
        );
    }
    out!("{text}");
    Ok(())
}
