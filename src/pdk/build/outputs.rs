//! What `metafab pdk build` and `metafab pdk convergence` write: the library file, its figures
//! and `summary.json`; the comparison of a rebuild with a committed library (`--check`); the
//! convergence study's JSON, markdown and charts. The CLI only parses arguments and prints.

use super::convergence::Study;
use super::{compare, plots, Built};
use crate::error::{Error, Result};
use crate::plot::{line_chart, Series};
use crate::rcwa::Factorisation;
use std::path::Path;

/// Tolerance of `--check` on every number of the library (absolute).
pub const CHECK_TOLERANCE: f64 = 1e-6;

/// Compare a rebuild with the library at `library_path`: the differences beyond
/// [`CHECK_TOLERANCE`] (empty: they match).
pub fn check(built: &Built, library_path: &Path) -> Result<Vec<String>> {
    let old = crate::pdk::Library::load(library_path)?;
    Ok(compare(&built.library, &old, CHECK_TOLERANCE))
}

/// Write the library to `library_path`, its figures and `summary.json` to `dir`; return the
/// summary (also what `--json` prints).
pub fn write_outputs(
    built: &Built,
    library_path: &Path,
    dir: &Path,
    seconds: f64,
) -> Result<serde_json::Value> {
    if let Some(parent) = library_path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    }
    crate::io::write_json(library_path, &built.library)?;
    let mut figures = plots::write_all(built, dir)?;
    let lib = &built.library;
    // The cover sweep and the composition check.
    let h_lib = lib.cell.cover_thickness_um - lib.cell.post_height_um;
    let best = built
        .cover
        .iter()
        .max_by(|a, b| {
            a.mean_transmission_reselected
                .total_cmp(&b.mean_transmission_reselected)
        })
        .expect("non-empty sweep");
    crate::io::write_json(
        dir.join("cover_sweep.json"),
        &serde_json::json!({
            "definition": "mean zero-order power transmission (TE and TM averaged) of the seven posts, weighted over the substrate incidence angles by the [selection] weights, light leaving the cover at normal, against the SiO2 thickness above the posts; `reselected`: the posts chosen again at each thickness by the build's rule; `fixed_posts`: the library's posts; from one RCWA angle sweep of the post layer recomposed with each film (pdk::exit)",
            "library_cover_above_posts_um": h_lib,
            "best_cover_above_posts_um": best.cover_above_posts_um,
            "best_mean_transmission": best.mean_transmission_reselected,
            "weights": built.weights,
            "angles_deg": lib.table.angles_deg,
            "points": built.cover,
        }),
    )?;
    figures.extend(line_chart(
        dir.join("cover_sweep"),
        &format!(
            "{}: mean T of the posts vs SiO2 above the posts (angle-weighted, 532 nm)",
            lib.material
        ),
        "SiO2 above the posts (um)",
        "mean zero-order T",
        &[
            Series::line(
                "posts re-chosen at each thickness",
                built
                    .cover
                    .iter()
                    .map(|p| (p.cover_above_posts_um, p.mean_transmission_reselected))
                    .collect(),
            ),
            Series::dashed(
                "library's posts",
                built
                    .cover
                    .iter()
                    .map(|p| (p.cover_above_posts_um, p.mean_transmission_fixed_posts))
                    .collect(),
            ),
            Series::line(
                "re-chosen, normal incidence only",
                built
                    .cover
                    .iter()
                    .map(|p| (p.cover_above_posts_um, p.mean_transmission_normal))
                    .collect(),
            ),
            Series::points(
                "library",
                built
                    .cover
                    .iter()
                    .filter(|p| (p.cover_above_posts_um - h_lib).abs() < 0.011)
                    .map(|p| (p.cover_above_posts_um, p.mean_transmission_reselected))
                    .collect(),
            ),
        ],
    )?);
    let worst = |k: usize| -> f64 {
        built
            .composition
            .iter()
            .flatten()
            .flatten()
            .map(|e| e[0][k].max(e[1][k]))
            .fold(0.0, f64::max)
    };
    crate::io::write_json(
        dir.join("composition.json"),
        &serde_json::json!({
            "definition": "the library's table (post layer composed with the cover film, pdk::exit) against the whole stack solved by RCWA at the same harmonics: per check wavelength, post and angle, [TE, TM] of [|phase difference| rad (where both |t| > 0.05, else 0), |T difference|]; large where a lattice order couples the layer to the exit (evanescent orders that do not decay over the cover, or orders that propagate in the oxide)",
            "wavelengths_um": built.check_wavelengths_um,
            "angles_deg": lib.table.angles_deg,
            "worst_phase_rad": worst(0),
            "worst_transmission": worst(1),
            "errors": built.composition,
        }),
    )?;
    let comp_series = worst_phase_series(
        &built.composition,
        &built.check_wavelengths_um,
        &lib.table.angles_deg,
    );
    figures.extend(line_chart(
        dir.join("composition_phase"),
        &format!(
            "{}: layer + film composition vs whole-stack RCWA, worst post and polarisation",
            lib.material
        ),
        "incidence angle in the substrate (deg)",
        "|phase difference| (rad)",
        &comp_series,
    )?);
    if let Some(c) = &lib.convergence {
        figures.extend(write_table_convergence(lib, c, dir)?);
    }
    let summary = serde_json::json!({
        "material": lib.material,
        "material_source": lib.material_source,
        "harmonics": lib.harmonics,
        "harmonic_ladder": lib.convergence.as_ref().map(|c| &c.ladder),
        "table_entries": lib.convergence.as_ref().map(|c| c.entries),
        "table_entries_converged": lib.convergence.as_ref().map(|c| c.converged),
        "library": library_path,
        "phi0_rad": built.phi0_rad,
        "selection_cost": "sum over table angles a of w_a * mean over delta in {-2,0,+2} nm of mean over TE, TM of |a_a(d+delta) exp(-i c_a) - exp(i target)|^2, a = zero-order amplitude with |a|^2 = T (post layer composed with the cover film, leaving at normal), c_a = that angle's common phase",
        "selection_weights": built.weights,
        "cover_above_posts_um": h_lib,
        "composition_worst_phase_rad": worst(0),
        "composition_worst_transmission": worst(1),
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
        "build_seconds": seconds,
        "figures": figures,
    });
    crate::io::write_json(dir.join("summary.json"), &summary)?;
    Ok(summary)
}

/// Write the convergence study to `out` (`rcwa_convergence.json`, `.md` and two charts) and
/// return the markdown.
pub fn write_convergence(
    study: &Study,
    out: &Path,
    material: &str,
    wavelength_um: f64,
    angle_deg: f64,
    diameters: &[f64],
    ns: &[usize],
) -> Result<String> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    crate::io::write_json(out.join("rcwa_convergence.json"), &study)?;
    let mut md = study.markdown();
    md += "\n## Worst phase error over the three posts\n\n| N | Laurent (rad) | normal vector (rad) |\n| --- | --- | --- |\n";
    for &n in ns {
        md += &format!(
            "| {n} | {:.2e} | {:.2e} |\n",
            study.worst_phase_error(Factorisation::Laurent, n),
            study.worst_phase_error(Factorisation::NormalVector, n)
        );
    }
    crate::io::write_atomic(out.join("rcwa_convergence.md"), md.as_bytes())?;
    let mut by_n = Vec::new();
    let mut by_t = Vec::new();
    for f in [Factorisation::Laurent, Factorisation::NormalVector] {
        for &d in diameters {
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
        out.join("rcwa_convergence"),
        &format!(
            "Phase error vs harmonics N, {} post, {:.0} nm, {} deg (ref: normal vector N={})",
            material,
            wavelength_um * 1000.0,
            angle_deg,
            study.reference_harmonics
        ),
        "harmonics N ((2N+1)^2 orders)",
        "log10 phase error (rad)",
        &by_n,
    )?;
    line_chart(
        out.join("rcwa_convergence_time"),
        "Phase error vs wall time per solve (one thread)",
        "log10 wall seconds per solve",
        "log10 phase error (rad)",
        &by_t,
    )?;
    Ok(md)
}

/// Write the accuracy map (`accuracy.json`, and a chart of the worst phase difference over the
/// posts and polarisations against angle, one line per wavelength) into `dir`.
pub fn write_accuracy(
    acc: &super::accuracy::Accuracy,
    dir: &Path,
) -> Result<Vec<std::path::PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let json = dir.join("accuracy.json");
    crate::io::write_json(
        &json,
        &serde_json::json!({
            "definition": "the library's composed table entry (post layer + cover film, leaving at the incident direction) at `harmonics` against the same at `reference_harmonics`: errors[wavelength][post][angle] = [TE, TM] of [|phase difference| rad (where both |t| > 0.05, else 0), |T difference|]; tolerance 0.02 rad and 0.01 in T",
            "map": acc,
        }),
    )?;
    let mut files = vec![json];
    let mut series = worst_phase_series(&acc.errors, &acc.wavelengths_um, &acc.angles_deg);
    series.push(Series::dashed(
        "0.02 rad",
        vec![(0.0, 0.02), (*acc.angles_deg.last().unwrap_or(&45.0), 0.02)],
    ));
    files.extend(line_chart(
        dir.join("accuracy_phase"),
        &format!(
            "table phase error: N = {} vs N = {}, worst post and polarisation",
            acc.harmonics, acc.reference_harmonics
        ),
        "incidence angle in the substrate (deg)",
        "|phase difference| (rad)",
        &series,
    )?);
    Ok(files)
}

/// The whole table's convergence map (`harmonics.json`) and two charts against wavelength:
/// the worst Cauchy phase difference over posts and polarisations, one line per angle, and the
/// number of entries stored at each harmonic count.
fn write_table_convergence(
    lib: &crate::pdk::Library,
    c: &crate::pdk::TableConvergence,
    dir: &Path,
) -> Result<Vec<std::path::PathBuf>> {
    let t = &lib.table;
    let not_converged: Vec<serde_json::Value> = (0..lib.posts.len())
        .flat_map(|p| {
            (0..t.wavelengths_um.len())
                .flat_map(move |w| (0..t.angles_deg.len()).map(move |a| (p, w, a)))
        })
        .filter(|&(p, w, a)| !super::refine::within(&c.cauchy[p][w][a]))
        .map(|(p, w, a)| {
            serde_json::json!({
                "post": p, "diameter_nm": (lib.posts[p].diameter_um * 1000.0).round(),
                "wavelength_um": t.wavelengths_um[w], "angle_deg": t.angles_deg[a],
                "harmonics": c.harmonics[p][w][a], "cauchy": c.cauchy[p][w][a],
            })
        })
        .collect();
    let json = dir.join("harmonics.json");
    crate::io::write_json(
        &json,
        &serde_json::json!({
            "definition": "harmonics chosen per table entry: each (post, wavelength, angle) entry climbs `ladder` until the composed response (post layer + cover film, leaving at the incident direction) at two successive counts agrees within tolerance_phase_rad (where both |t| > 0.05) and tolerance_transmission, TE and TM; it keeps the higher count's solve. harmonics[post][wavelength][angle] = count stored; cauchy[post][wavelength][angle] = [TE, TM] of [|phase difference| rad, |T difference|] between it and the rung below; not_converged lists the entries still apart at the top of the ladder",
            "material": lib.material,
            "wavelengths_um": t.wavelengths_um,
            "angles_deg": t.angles_deg,
            "diameters_nm": lib.posts.iter().map(|p| (p.diameter_um * 1000.0).round()).collect::<Vec<_>>(),
            "convergence": c,
            "not_converged": not_converged,
        }),
    )?;
    let mut files = vec![json];
    let worst = |w: usize, a: usize| {
        c.cauchy
            .iter()
            .map(|p| p[w][a][0][0].max(p[w][a][1][0]))
            .fold(0.0, f64::max)
            .max(1e-6)
    };
    let mut series: Vec<Series> = t
        .angles_deg
        .iter()
        .enumerate()
        .map(|(a, ang)| {
            Series::line(
                format!("{ang:.0} deg"),
                t.wavelengths_um
                    .iter()
                    .enumerate()
                    .map(|(w, &wl)| (wl * 1000.0, worst(w, a).log10()))
                    .collect(),
            )
        })
        .collect();
    let (w0, w1) = (
        t.wavelengths_um[0] * 1000.0,
        t.wavelengths_um[t.wavelengths_um.len() - 1] * 1000.0,
    );
    series.push(Series::dashed(
        "0.02 rad",
        vec![
            (w0, c.tolerance_phase_rad.log10()),
            (w1, c.tolerance_phase_rad.log10()),
        ],
    ));
    files.extend(line_chart(
        dir.join("harmonics_cauchy"),
        &format!(
            "{}: stored entry vs the count below it (ladder {:?}), worst post and polarisation",
            lib.material, c.ladder
        ),
        "wavelength (nm)",
        "log10 |phase difference| (rad)",
        &series,
    )?);
    let counts: Vec<Series> = c
        .ladder
        .iter()
        .map(|&n| {
            Series::line(
                format!("N = {n}"),
                t.wavelengths_um
                    .iter()
                    .enumerate()
                    .map(|(w, &wl)| {
                        let k = c
                            .harmonics
                            .iter()
                            .flat_map(|p| &p[w])
                            .filter(|&&m| m == n)
                            .count();
                        (wl * 1000.0, k as f64)
                    })
                    .collect(),
            )
        })
        .collect();
    files.extend(line_chart(
        dir.join("harmonics_count"),
        &format!(
            "{}: table entries stored at each harmonic count",
            lib.material
        ),
        "wavelength (nm)",
        "entries (posts x angles)",
        &counts,
    )?);
    Ok(files)
}

/// One line per wavelength of an error map `[wavelength][post][angle]` of `[TE, TM]` of
/// `[|dphase|, |dT|]`: the worst phase difference over the posts and polarisations against angle.
fn worst_phase_series(
    errors: &[Vec<Vec<[[f64; 2]; 2]>>],
    wavelengths_um: &[f64],
    angles_deg: &[f64],
) -> Vec<Series> {
    wavelengths_um
        .iter()
        .zip(errors)
        .map(|(w, per_post)| {
            Series::line(
                format!("{:.0} nm", w * 1000.0),
                angles_deg
                    .iter()
                    .enumerate()
                    .map(|(ai, &a)| {
                        let e = per_post
                            .iter()
                            .map(|p| p[ai][0][0].max(p[ai][1][0]))
                            .fold(0.0, f64::max);
                        (a, e)
                    })
                    .collect(),
            )
        })
        .collect()
}
