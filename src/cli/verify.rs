//! `metafab verify RECIPE [--out DIR]`: read the masks in DIR back, check the design rules and
//! the phase error, write `drc.json`, `phase_error.json`, `verify.md`; exit 3 when a rule fails.

use super::Global;
use metafab::verify::{NeighbourSearch, VerifyInputs, VerifyOptions};
use metafab::{Error, Result};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recipe file.
    #[arg(default_value = "layouts/fisheye140.toml")]
    recipe: PathBuf,
    /// Folder with metasurface.gds, aperture.gds and design.json (default out/<recipe stem>/).
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    pdk: super::PdkArgs,
    /// Neighbour search of the gap rule: the lattice (fast) or an R-tree (reference).
    #[arg(long, default_value = "lattice", value_parser = ["lattice", "rtree"])]
    neighbours: String,
}

pub fn run(global: &Global, args: Args) -> Result<()> {
    let loaded = metafab::recipe::load(&args.recipe)?;
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| super::default_out_dir(&loaded));
    // A folder that does not exist holds no masks: the read names the missing file.
    let _lock = dir
        .is_dir()
        .then(|| metafab::io::DirLock::acquire(&dir))
        .transpose()?;
    let pdk = args.pdk.resolve(&loaded)?;
    let s = &loaded.recipe.system;
    let inputs = VerifyInputs {
        pdk: &pdk,
        metasurface_diameter_um: s.metasurface.diameter_um,
        aperture_diameter_um: s.aperture.diameter_um,
        dir: dir.clone(),
        use_local_angle: loaded.recipe.layout.use_local_angle,
        owner: Some(metafab::design::file::DesignOwner::of(
            &loaded.recipe.name,
            s,
        )),
        stack: Some(metafab::straylight::StackSpec { system: s.clone() }),
    };
    let opts = VerifyOptions {
        neighbour: if args.neighbours == "rtree" {
            NeighbourSearch::RTree
        } else {
            NeighbourSearch::Lattice
        },
        ..VerifyOptions::default()
    };
    let progress = metafab::progress::Progress::bar(6, "verify", global.quiet);
    let out = metafab::verify::run(&inputs, &opts, &progress)?;
    progress.finish();
    let d = &out.drc;
    let failed: Vec<String> = d
        .violations
        .iter()
        .filter(|e| e.count > 0)
        .map(|e| format!("{} x{}", e.rule, e.count))
        .collect();
    if global.json {
        let summary = serde_json::json!({
            "dir": dir,
            "pass": d.pass,
            "posts_checked": d.posts_checked,
            "errors": d.violations.iter().filter(|e| e.count > 0).map(|e| (e.rule, e.count)).collect::<std::collections::BTreeMap<_, _>>(),
            "warnings": d.warnings.iter().filter(|e| e.count > 0).map(|e| (e.rule, e.count)).collect::<std::collections::BTreeMap<_, _>>(),
            "phase_error": out.phase.as_ref().map(|p| serde_json::json!({"rms_rad": p.rms_rad, "max_rad": p.max_rad, "marechal_strehl": p.marechal_strehl, "aliased_area_fraction": p.aliased_area_fraction})),
            "timings_s": out.timings,
            "files": out.files,
        });
        outln!("{}", serde_json::to_string_pretty(&summary).expect("json"));
    } else {
        outln!(
            "{}: {}",
            dir.display(),
            if d.pass { "PASS" } else { "FAIL" }
        );
        outln!("  posts checked                {}", d.posts_checked);
        for e in d
            .violations
            .iter()
            .chain(&d.warnings)
            .filter(|e| e.count > 0)
        {
            let ex = e
                .examples
                .first()
                .map(|v| {
                    format!(
                        " first at ({:.3}, {:.3}) um, measured {:.3} {} (limit {:.3})",
                        v.position_um[0], v.position_um[1], v.measured, v.unit, v.limit
                    )
                })
                .unwrap_or_default();
            outln!("  {:<28} {:>9} {:?}{ex}", e.rule, e.count, e.severity);
        }
        if out.phase.is_none() {
            outln!(
                "  phase error                  not measured: {}",
                out.phase_note
            );
        }
        if let Some(p) = &out.phase {
            outln!(
                "  phase error RMS / max        {:.4} / {:.4} rad",
                p.rms_rad,
                p.max_rad
            );
            outln!("  Marechal Strehl exp(-s^2)    {:.4}", p.marechal_strehl);
            outln!(
                "  aliased area fraction        {:.4}",
                p.aliased_area_fraction
            );
        }
        outln!("  time                         {:.2} s (read {:.2}, place {:.2}, gaps {:.2}, phase {:.2})", out.timings.total_s + out.timings.reports_s, out.timings.read_s, out.timings.place_s, out.timings.gaps_s, out.timings.phase_s);
        outln!(
            "  report                       {}",
            dir.join("verify.md").display()
        );
    }
    if d.pass {
        Ok(())
    } else {
        Err(Error::CheckFailed(format!(
            "design rules failed: {}",
            failed.join(", ")
        )))
    }
}
