//! `metafab pdk build` (sweep, choose posts, tabulate, write `pdk/library_<material>.json`,
//! figures and a summary; `--check` recomputes and compares with the committed file) and
//! `metafab pdk convergence` (harmonic-count study behind the library's count).

use super::Global;
use metafab::pdk::build::{self, convergence, materials, plots, BuildOptions};
use metafab::pdk::Library;
use metafab::plot::{line_chart, Series};
use metafab::progress::Progress;
use metafab::rcwa::Factorisation;
use metafab::{Error, Result};
use std::path::PathBuf;
use std::time::Instant;

/// Tolerance of `--check` on every number of the library (absolute).
pub const CHECK_TOLERANCE: f64 = 1e-6;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Sub,
}

#[derive(Debug, clap::Subcommand)]
enum Sub {
    /// Build the meta-atom library for one post material.
    Build(BuildArgs),
    /// Phase and transmission against harmonic count, Laurent vs normal-vector.
    Convergence(ConvArgs),
}

#[derive(Debug, clap::Args)]
struct BuildArgs {
    /// Post material key (si_lowloss, si_green2008, si_lossless, si_aspnes, si_schinke,
    /// asi_franta, asi_karaman).
    #[arg(long, default_value = "si_lowloss")]
    material: String,
    /// Recompute and compare with the existing library instead of writing it.
    #[arg(long)]
    check: bool,
    /// Folder the library is written to (and read from with --check).
    #[arg(long, default_value = "pdk")]
    out: PathBuf,
    /// PDK folder with rules.toml and materials/.
    #[arg(long, default_value = "pdk")]
    pdk: PathBuf,
    /// Folder for figures and the summary.
    #[arg(long, default_value = "reports/pdk")]
    reports: PathBuf,
    /// Harmonics per direction.
    #[arg(long, default_value_t = build::LIBRARY_HARMONICS)]
    harmonics: usize,
}

#[derive(Debug, clap::Args)]
struct ConvArgs {
    #[arg(long, default_value = "si_lowloss")]
    material: String,
    #[arg(long, default_value = "pdk")]
    pdk: PathBuf,
    /// Highest harmonic count (the reference).
    #[arg(long, default_value_t = 11)]
    max_harmonics: usize,
    /// Output folder.
    #[arg(long, default_value = "reports")]
    out: PathBuf,
    /// Wavelength (um).
    #[arg(long, default_value_t = 0.532)]
    wavelength: f64,
    /// Incidence angle in the substrate (deg, x-z plane).
    #[arg(long, default_value_t = 0.0)]
    angle: f64,
}

pub fn run(global: &Global, args: Args) -> Result<()> {
    match args.command {
        Sub::Build(a) => run_build(global, a),
        Sub::Convergence(a) => run_convergence(global, a),
    }
}

fn run_build(global: &Global, a: BuildArgs) -> Result<()> {
    materials::choice(&a.material)?;
    let options = BuildOptions {
        material: a.material.clone(),
        harmonics: a.harmonics,
        ..BuildOptions::default()
    };
    let progress = Progress::bar(1, "pdk build", global.quiet);
    let t = Instant::now();
    let built = build::build(&a.pdk, &options, &progress)?;
    let secs = t.elapsed().as_secs_f64();
    let path = a.out.join(format!("library_{}.json", a.material));
    if a.check {
        let old = Library::load(&path)?;
        let diffs = build::compare(&built.library, &old, CHECK_TOLERANCE);
        if diffs.is_empty() {
            outln!(
                "{}: matches the recomputation (tolerance {CHECK_TOLERANCE:.0e}), {:.1} s",
                path.display(),
                secs
            );
            return Ok(());
        }
        for d in &diffs {
            eprintln!("mismatch: {d}");
        }
        return Err(Error::CheckFailed(format!(
            "{} differs from the recomputation in {} place(s)",
            path.display(),
            diffs.len()
        )));
    }
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    metafab::io::write_json(&path, &built.library)?;
    let dir = a.reports.join(&a.material);
    let figures = plots::write_all(&built, &dir)?;
    let lib = &built.library;
    let summary = serde_json::json!({
        "material": lib.material,
        "material_source": lib.material_source,
        "harmonics": lib.harmonics,
        "library": path,
        "phi0_rad": built.phi0_rad,
        "selection_cost": "mean over delta in {-2,0,+2} nm of |a(d+delta) - exp(i target)|^2, a = zero-order amplitude with |a|^2 = T",
        "posts": built.chosen.iter().zip(&lib.posts).map(|(c, p)| serde_json::json!({
            "diameter_nm": (p.diameter_um * 1000.0).round(),
            "phase_rad": p.phase_rad,
            "transmission": p.transmission,
            "phase_error_rad": c.phase_error_rad,
            "dphase_dd_rad_per_nm": p.dphase_dd_rad_per_nm,
            "phase_change_for_2nm_rad": 2.0 * p.dphase_dd_rad_per_nm,
            "cost": c.cost,
        })).collect::<Vec<_>>(),
        "mean_transmission": built.mean_transmission,
        "rms_phase_error_rad": (built.chosen.iter().map(|c| c.phase_error_rad.powi(2)).sum::<f64>() / built.chosen.len() as f64).sqrt(),
        "solves": built.solves,
        "build_seconds": secs,
        "figures": figures,
    });
    metafab::io::write_json(dir.join("summary.json"), &summary)?;
    if global.json {
        outln!("{}", serde_json::to_string_pretty(&summary).expect("json"));
    } else {
        outln!(
            "{}: {} posts, N = {}",
            path.display(),
            lib.posts.len(),
            lib.harmonics
        );
        outln!("  post  d (nm)  phase (rad)  T       phase err  dphi/dd (rad/nm)");
        for (i, (c, p)) in built.chosen.iter().zip(&lib.posts).enumerate() {
            outln!(
                "  {i:>4}  {:>6.0}  {:>11.4}  {:.4}  {:>+9.4}  {:>+8.4}",
                p.diameter_um * 1000.0,
                p.phase_rad,
                p.transmission,
                c.phase_error_rad,
                p.dphase_dd_rad_per_nm
            );
        }
        outln!(
            "  mean T {:.4}; {} solves in {:.1} s",
            built.mean_transmission,
            built.solves,
            secs
        );
        outln!("  figures and summary in {}", dir.display());
    }
    Ok(())
}

fn run_convergence(global: &Global, a: ConvArgs) -> Result<()> {
    let (c, post) = materials::load(&a.material, &a.pdk.join("materials"))?;
    let model = build::cell::CellModel::reference(c.key, post);
    let ns: Vec<usize> = (1..=a.max_harmonics).collect();
    let diameters = [0.08, 0.13, 0.18];
    let progress = Progress::bar(1, "convergence", global.quiet);
    let study = convergence::run(&model, a.wavelength, a.angle, &diameters, &ns, &progress)?;
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    metafab::io::write_json(a.out.join("rcwa_convergence.json"), &study)?;
    let mut md = study.markdown();
    md += "\n## Worst phase error over the three posts\n\n| N | Laurent (rad) | normal vector (rad) |\n| --- | --- | --- |\n";
    for &n in &ns {
        md += &format!(
            "| {n} | {:.2e} | {:.2e} |\n",
            study.worst_phase_error(Factorisation::Laurent, n),
            study.worst_phase_error(Factorisation::NormalVector, n)
        );
    }
    metafab::io::write_atomic(a.out.join("rcwa_convergence.md"), md.as_bytes())?;
    let mut by_n = Vec::new();
    let mut by_t = Vec::new();
    for f in [Factorisation::Laurent, Factorisation::NormalVector] {
        for &d in &diameters {
            let rows: Vec<_> = study
                .rows
                .iter()
                .filter(|r| {
                    r.factorisation == f
                        && r.diameter_um == d
                        && r.harmonics < study.reference_harmonics
                })
                .collect();
            let name = format!("{f:?} d={:.0} nm", d * 1000.0);
            by_n.push(Series::line(
                name.clone(),
                rows.iter()
                    .map(|r| (r.harmonics as f64, r.phase_error_rad.max(1e-6).log10()))
                    .collect(),
            ));
            by_t.push(Series::line(
                name,
                rows.iter()
                    .map(|r| {
                        (
                            r.seconds_per_solve.log10(),
                            r.phase_error_rad.max(1e-6).log10(),
                        )
                    })
                    .collect(),
            ));
        }
    }
    by_n.push(Series::dashed(
        "0.02 rad",
        vec![
            (1.0, 0.02f64.log10()),
            (study.reference_harmonics as f64, 0.02f64.log10()),
        ],
    ));
    line_chart(
        a.out.join("rcwa_convergence"),
        &format!(
            "Phase error vs harmonics N, {} post, {:.0} nm, {} deg (ref: normal vector N={})",
            c.key,
            a.wavelength * 1000.0,
            a.angle,
            study.reference_harmonics
        ),
        "harmonics N ((2N+1)^2 orders)",
        "log10 phase error (rad)",
        &by_n,
    )?;
    line_chart(
        a.out.join("rcwa_convergence_time"),
        "Phase error vs wall time per solve (one thread)",
        "log10 wall seconds per solve",
        "log10 phase error (rad)",
        &by_t,
    )?;
    if !global.json {
        out!("{md}");
    }
    Ok(())
}
