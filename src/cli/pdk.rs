//! `metafab pdk build` (sweep, choose posts, tabulate, write `pdk/library_<material>.json`,
//! figures and a summary; `--check` recomputes and compares with the committed file) and
//! `metafab pdk convergence` (harmonic-count study behind the library's count).

use super::Global;
use metafab::pdk::build::{self, convergence, materials, outputs, BuildOptions};
use metafab::progress::Progress;
use metafab::{Error, Result};
use std::path::PathBuf;
use std::time::Instant;

use outputs::CHECK_TOLERANCE;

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
    /// The committed library's posts solved with every entry at its base harmonic count (the
    /// ladder's first, before the per-entry refinement) against a higher count (an error map).
    Accuracy(AccArgs),
}

#[derive(Debug, clap::Args)]
struct AccArgs {
    #[arg(long, default_value = "si_lowloss")]
    material: String,
    #[arg(long, default_value = "pdk")]
    pdk: PathBuf,
    /// Reference harmonic count.
    #[arg(long, default_value_t = 7)]
    reference: usize,
    /// Wavelengths (um, comma-separated) of the map; every table angle is solved.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "0.40,0.45,0.532,0.60,0.65,0.70"
    )]
    wavelengths: Vec<f64>,
    /// Folder for accuracy.json and its chart.
    #[arg(long, default_value = "reports/pdk")]
    reports: PathBuf,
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
    /// Harmonic counts per direction, comma-separated and ascending: the sweep and the
    /// selection at the first; every table entry climbs the rest until two successive counts
    /// agree within 0.02 rad and 0.01 in T. One count: every entry at it.
    #[arg(long, value_delimiter = ',', default_value = "5,7,9")]
    harmonics: Vec<usize>,
    /// Choose the posts at normal incidence only (ignore rules.toml [selection]).
    #[arg(long)]
    normal_only: bool,
    /// Table wavelengths (um, comma-separated; default 0.40 to 0.70 in 0.01 steps). A short
    /// list gives a quick build (the selection and the cover sweep are at the design
    /// wavelength whatever the table holds).
    #[arg(long, value_delimiter = ',')]
    wavelengths: Option<Vec<f64>>,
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
        Sub::Accuracy(a) => run_accuracy(global, a),
    }
}

fn run_accuracy(global: &Global, a: AccArgs) -> Result<()> {
    let (c, post) = materials::load(&a.material, &a.pdk.join("materials"))?;
    let lib = metafab::pdk::Library::load(a.pdk.join(format!("library_{}.json", a.material)))?;
    let h = lib.cell.cover_thickness_um - lib.cell.post_height_um;
    let model = build::cell::CellModel::reference(c.key, post, h);
    let ds: Vec<f64> = lib.posts.iter().map(|p| p.diameter_um).collect();
    let n = ds.len() * a.wavelengths.len() * lib.table.angles_deg.len() * 2;
    let progress = Progress::bar(n as u64, "accuracy", global.quiet);
    let t = Instant::now();
    let acc = build::accuracy::run(
        &model,
        &ds,
        &a.wavelengths,
        &lib.table.angles_deg,
        lib.harmonics,
        a.reference,
        &progress,
    )?;
    progress.finish();
    let dir = a.reports.join(&a.material);
    let files = outputs::write_accuracy(&acc, &dir)?;
    outln!(
        "N = {} vs N = {}: {} of {} entries within 0.02 rad and 0.01 in T; worst {:.3} rad, {:.3} in T; {:.0} s; {}",
        acc.harmonics,
        acc.reference_harmonics,
        acc.within_tolerance,
        acc.entries,
        acc.worst_phase_rad,
        acc.worst_transmission,
        t.elapsed().as_secs_f64(),
        files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", ")
    );
    Ok(())
}

fn run_build(global: &Global, a: BuildArgs) -> Result<()> {
    materials::choice(&a.material)?;
    let options = BuildOptions {
        material: a.material.clone(),
        harmonics: a.harmonics.first().copied().unwrap_or(0),
        refine: a.harmonics.get(1..).unwrap_or_default().to_vec(),
        normal_only: a.normal_only,
        ..BuildOptions::default()
    };
    let mut options = options;
    if a.harmonics.is_empty()
        || a.harmonics.iter().any(|&n| !(1..=15).contains(&n))
        || a.harmonics.windows(2).any(|p| p[1] <= p[0])
    {
        return Err(Error::input(
            "--harmonics",
            format!("{:?}", a.harmonics),
            "allowed: harmonic counts from 1 to 15, strictly ascending",
        ));
    }
    if let Some(w) = a.wavelengths.clone() {
        if w.is_empty()
            || w.iter().any(|x| !(x.is_finite() && *x > 0.0))
            || w.windows(2).any(|p| p[1] <= p[0])
        {
            return Err(Error::input(
                "--wavelengths",
                format!("{w:?}"),
                "allowed: positive wavelengths in um, strictly ascending",
            ));
        }
        options.wavelengths_um = w;
    }
    let progress = Progress::bar(1, "pdk build", global.quiet);
    let t = Instant::now();
    let built = build::build(&a.pdk, &options, &progress)?;
    let secs = t.elapsed().as_secs_f64();
    let path = a.out.join(format!("library_{}.json", a.material));
    if a.check {
        let diffs = outputs::check(&built, &path)?;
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
    let dir = a.reports.join(&a.material);
    let summary = outputs::write_outputs(&built, &path, &dir, secs)?;
    let lib = &built.library;
    if global.json {
        outln!("{}", serde_json::to_string_pretty(&summary).expect("json"));
    } else {
        outln!(
            "{}: {} posts, N = {}",
            path.display(),
            lib.posts.len(),
            lib.harmonics
        );
        if let Some(c) = &lib.convergence {
            let at = |n: usize| {
                c.harmonics
                    .iter()
                    .flatten()
                    .flatten()
                    .filter(|&&m| m == n)
                    .count()
            };
            let per: Vec<String> = c.ladder[1..]
                .iter()
                .map(|&n| format!("{} at N = {n}", at(n)))
                .collect();
            outln!(
                "  table entries: {} of {} converged within {} rad and {} in T; {}",
                c.converged,
                c.entries,
                c.tolerance_phase_rad,
                c.tolerance_transmission,
                per.join(", ")
            );
        }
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
    let rules = metafab::pdk::Rules::load(a.pdk.join("rules.toml"))?;
    let cover = rules
        .stack
        .as_ref()
        .map_or(0.735, |s| s.cover_above_posts_um);
    let model = build::cell::CellModel::reference(c.key, post, cover);
    let ns: Vec<usize> = (1..=a.max_harmonics).collect();
    let diameters = [0.08, 0.13, 0.18];
    let progress = Progress::bar(1, "convergence", global.quiet);
    let study = convergence::run(&model, a.wavelength, a.angle, &diameters, &ns, &progress)?;
    let md = outputs::write_convergence(
        &study,
        &a.out,
        c.key,
        a.wavelength,
        a.angle,
        &diameters,
        &ns,
    )?;
    if !global.json {
        out!("{md}");
    }
    Ok(())
}
