//! Benchmark: speed against accuracy of the back-simulation's models of a post (`point`, `cell`,
//! and the brute-force `subcell` for m = 2, 3, 4, ...), on the default design's ideal 7-level
//! metasurface (`metafab backsim --ideal 7`) at 0, 40 and 70 deg, 532 nm. The reference is the
//! sub-cell efficiency extrapolated in m (it converges to the exact piecewise-constant field as
//! 1 / m^2): the least-squares fit E(m) = E_inf + A / m^2 + B / m^4 over every m run, with the
//! two-point Richardson estimates (E_inf = (b^2 E_b - a^2 E_a) / (b^2 - a^2)) and the exact
//! three-point fits printed beside it as its spread. Each (model, field) is one `metafab backsim`
//! process (one field, TE only: the ideal library is the same for TE and TM), timed by wall
//! clock (fastest of 3 runs, 2 for runs of 30 s or more) and `wait4` peak RSS. Prints a table, writes
//! `reports/bench/backsim_subcell.json` and the chart
//! `reports/backsim/cell_model_speed_accuracy.{png,svg}`.
//!
//! ```text
//! cargo build --release
//! cargo run --release --example bench_subcell -- --bin target/release/metafab \
//!     --dir out/fisheye140 [--m 2,3,4,5,6]
//! ```
//! `--dir` needs the default recipe's `design.json` (from `metafab run` or `metafab design`);
//! `--replot` redraws the chart from the JSON without running anything.

use metafab::plot::{draw_both, plot_err, Drawable};
use plotters::prelude::*;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

const FIELDS: [f64; 3] = [0.0, 40.0, 70.0];

struct Args {
    bin: PathBuf,
    dir: PathBuf,
    ms: Vec<usize>,
    /// Redraw the chart from the JSON written before, running nothing.
    replot: bool,
}

fn args(root: &Path) -> Args {
    let mut a = Args {
        bin: root.join("target/release/metafab"),
        dir: root.join("out/fisheye140"),
        ms: vec![2, 3, 4, 5, 6],
        replot: false,
    };
    let v: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < v.len() {
        if v[i] == "--replot" {
            a.replot = true;
            i += 1;
            continue;
        }
        let val = v.get(i + 1).cloned().unwrap_or_default();
        match v[i].as_str() {
            "--bin" => a.bin = PathBuf::from(val),
            "--dir" => a.dir = PathBuf::from(val),
            "--m" => {
                a.ms = val
                    .split(',')
                    .map(|s| s.parse().expect("--m 2,3,4"))
                    .collect()
            }
            other => panic!("unknown argument {other} (allowed: --bin, --dir, --m, --replot)"),
        }
        i += 2;
    }
    assert!(a.ms.len() >= 3, "--m needs at least three values");
    a
}

/// The default recipe with its `[backsim]` section replaced.
fn recipe(root: &Path, backsim: &str) -> String {
    let text = std::fs::read_to_string(root.join("layouts/fisheye140.toml")).expect("recipe");
    let i = text.find("[backsim]").expect("[backsim] section");
    format!("{}[backsim]\n{backsim}", &text[..i])
}

/// One `metafab backsim --ideal 7` process: (efficiencies by field at 532 nm, wall s, peak RSS MB).
fn backsim(bin: &Path, work: &Path, recipe_text: &str, design: &Path) -> (Vec<f64>, f64, f64) {
    if work.exists() {
        std::fs::remove_dir_all(work).expect("clean");
    }
    std::fs::create_dir_all(work).expect("mkdir");
    std::fs::copy(design, work.join("design.json")).expect("design.json");
    let r = work.join("r.toml");
    std::fs::write(&r, recipe_text).expect("recipe");
    let log = work.join("stderr.txt");
    let t = Instant::now();
    // Reaped by wait4 below (for its rusage), not by Child::wait.
    #[allow(clippy::zombie_processes)]
    let child = std::process::Command::new(bin)
        .args(["backsim", r.to_str().unwrap(), "--out"])
        .arg(work)
        .args(["--ideal", "7", "--quiet"])
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(&log).expect("stderr file"))
        .spawn()
        .expect("spawn metafab");
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: an all-zero rusage is a valid value; wait4 fills it for our own child.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: pid is our child, not yet waited for; the pointers are to live locals.
    let rc = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    let wall = t.elapsed().as_secs_f64();
    assert_eq!(rc, pid, "wait4");
    let err = std::fs::read_to_string(&log).unwrap_or_default();
    assert!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "metafab backsim failed: {err}"
    );
    let rep: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(work.join("backsim_ideal7/mtf.json")).expect("mtf.json"),
    )
    .expect("json");
    let eff = rep["fields"]
        .as_array()
        .expect("fields")
        .iter()
        .filter(|f| (f["wavelength_nm"].as_f64().unwrap() - 532.0).abs() < 0.5)
        .map(|f| f["efficiency"].as_f64().unwrap())
        .collect();
    (eff, wall, usage.ru_maxrss as f64 / 1024.0)
}

/// Least squares of y = c0 + c1 / m^2 + c2 / m^4 (normal equations, 3 x 3); returns c.
fn fit(ms: &[usize], ys: &[f64]) -> [f64; 3] {
    let basis = |m: usize| {
        let u = 1.0 / (m * m) as f64;
        [1.0, u, u * u]
    };
    let mut a = [[0.0; 4]; 3];
    for (&m, &y) in ms.iter().zip(ys) {
        let b = basis(m);
        for r in 0..3 {
            for c in 0..3 {
                a[r][c] += b[r] * b[c];
            }
            a[r][3] += b[r] * y;
        }
    }
    for i in 0..3 {
        let p = (i..3)
            .max_by(|&x, &y| a[x][i].abs().total_cmp(&a[y][i].abs()))
            .unwrap();
        a.swap(i, p);
        for r in 0..3 {
            if r != i {
                let f = a[r][i] / a[i][i];
                let row = a[i];
                for (c, v) in a[r].iter_mut().enumerate() {
                    *v -= f * row[c];
                }
            }
        }
    }
    [a[0][3] / a[0][0], a[1][3] / a[1][1], a[2][3] / a[2][2]]
}

/// Two-point Richardson in 1 / m^2.
fn richardson(a: usize, ea: f64, b: usize, eb: f64) -> f64 {
    let (a2, b2) = ((a * a) as f64, (b * b) as f64);
    (b2 * eb - a2 * ea) / (b2 - a2)
}

struct Row {
    model: String,
    m: Option<usize>,
    field: f64,
    efficiency: f64,
    wall_s: f64,
    walls: Vec<f64>,
    peak_rss_mb: f64,
}

struct Chart<'a> {
    rows: &'a [Row],
    reference: &'a [f64],
}

impl Drawable for Chart<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> metafab::Result<()> {
        let pts: Vec<(usize, f64, f64, String)> = self
            .rows
            .iter()
            .map(|r| {
                let k = FIELDS.iter().position(|&f| f == r.field).unwrap();
                let err = (r.efficiency - self.reference[k]).abs().max(1e-6);
                let label = match r.m {
                    Some(m) => format!("m={m}"),
                    None => r.model.clone(),
                };
                (k, r.wall_s, err, label)
            })
            .collect();
        let (t0, t1) = pts.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), p| {
            (lo.min(p.1), hi.max(p.1))
        });
        let (e0, e1) = pts.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), p| {
            (lo.min(p.2), hi.max(p.2))
        });
        let mut chart = ChartBuilder::on(area)
            .caption(
                "Ideal 7-level lens, 532 nm: efficiency error against wall time, per field",
                ("sans-serif", 20),
            )
            .margin(14)
            .x_label_area_size(45)
            .y_label_area_size(75)
            .build_cartesian_2d(
                (0.6 * t0..1.6 * t1).log_scale(),
                (0.5 * e0.min(0.01)..2.0 * e1.max(0.01)).log_scale(),
            )
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("wall time of one field (s), one metafab backsim process")
            .y_desc("|efficiency - sub-cell extrapolation|")
            .x_label_formatter(&|v| {
                // Only 1, 2 and 5 times a power of ten, once each.
                let d = v / 10f64.powf(v.log10().floor());
                if [1.0, 2.0, 5.0].iter().any(|k| (d - k).abs() < 1e-3) {
                    format!("{v:.0}")
                } else {
                    String::new()
                }
            })
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(plot_err)?;
        let colours = [
            RGBColor(31, 119, 180),
            RGBColor(214, 39, 40),
            RGBColor(44, 160, 44),
        ];
        for (k, &f) in FIELDS.iter().enumerate() {
            let c = colours[k];
            let mine: Vec<&(usize, f64, f64, String)> = pts.iter().filter(|p| p.0 == k).collect();
            // The sub-cell runs joined in order of m; point and cell as lone markers.
            let line: Vec<(f64, f64)> = mine
                .iter()
                .filter(|p| p.3.starts_with("m="))
                .map(|p| (p.1, p.2))
                .collect();
            chart
                .draw_series(LineSeries::new(line, c.stroke_width(1)))
                .map_err(plot_err)?;
            chart
                .draw_series(mine.iter().map(|p| Circle::new((p.1, p.2), 4, c.filled())))
                .map_err(plot_err)?
                .label(format!("{f:.0} deg"))
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
            chart
                .draw_series(mine.iter().map(|p| {
                    Text::new(
                        p.3.clone(),
                        (p.1 * 1.06, p.2 * 1.08),
                        ("sans-serif", 13).into_font().color(&c),
                    )
                }))
                .map_err(plot_err)?;
        }
        chart
            .draw_series(DashedLineSeries::new(
                vec![(0.6 * t0, 0.01), (1.6 * t1, 0.01)],
                8,
                5,
                BLACK.stroke_width(1),
            ))
            .map_err(plot_err)?
            .label("error 0.01")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(1)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(plot_err)?;
        Ok(())
    }
}

const CHART: &str = "reports/backsim/cell_model_speed_accuracy";
const JSON: &str = "reports/bench/backsim_subcell.json";

/// `--replot`: the chart again from the rows and references of the JSON.
fn replot(root: &Path) -> metafab::Result<()> {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join(JSON)).expect("json"))
            .expect("json");
    let rows: Vec<Row> = v["rows"]
        .as_array()
        .expect("rows")
        .iter()
        .map(|r| Row {
            model: r["model"].as_str().unwrap().into(),
            m: r["subcells"].as_u64().map(|m| m as usize),
            field: r["angle_deg"].as_f64().unwrap(),
            efficiency: r["efficiency"].as_f64().unwrap(),
            wall_s: r["wall_s"].as_f64().unwrap(),
            walls: Vec::new(),
            peak_rss_mb: r["peak_rss_mb"].as_f64().unwrap(),
        })
        .collect();
    let refs: Vec<f64> = v["references"]
        .as_array()
        .expect("references")
        .iter()
        .map(|r| r["reference"].as_f64().unwrap())
        .collect();
    draw_both(
        root.join(CHART),
        (900, 620),
        &Chart {
            rows: &rows,
            reference: &refs,
        },
    )?;
    Ok(())
}

fn main() -> metafab::Result<()> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let a = args(&root);
    if a.replot {
        return replot(&root);
    }
    let design = a.dir.join("design.json");
    assert!(design.is_file(), "no {}", design.display());
    let work = std::env::temp_dir().join(format!("bench_subcell_{}", std::process::id()));
    let mut rows = Vec::new();
    let mut models: Vec<(String, Option<usize>, String)> = vec![
        ("point".into(), None, "cell_model = \"point\"\n".into()),
        ("cell".into(), None, String::new()),
    ];
    for &m in &a.ms {
        models.push((
            "subcell".into(),
            Some(m),
            format!("cell_model = \"subcell\"\nsubcells = {m}\n"),
        ));
    }
    for (model, m, extra) in &models {
        for &field in &FIELDS {
            let text = recipe(
                &root,
                &format!(
                    "fields_deg = [{field:.1}]\nwavelengths_um = [0.532]\npolarisations = \"te\"\n{extra}"
                ),
            );
            // Repeated (3 runs under 30 s, else 2) and the fastest kept: the machine is shared,
            // and a run that first needs gigabytes waits for the kernel to free them.
            let (eff, wall, rss) = backsim(&a.bin, &work, &text, &design);
            let mut walls = vec![wall];
            let mut rss_max = rss;
            for _ in 0..if wall < 30.0 { 2 } else { 1 } {
                let (e2, w2, r2) = backsim(&a.bin, &work, &text, &design);
                assert_eq!(e2, eff, "the same run gave another efficiency");
                walls.push(w2);
                rss_max = rss_max.max(r2);
            }
            walls.sort_by(f64::total_cmp);
            let row = Row {
                model: model.clone(),
                m: *m,
                field,
                efficiency: eff[0],
                wall_s: walls[0],
                walls: walls.clone(),
                peak_rss_mb: rss_max,
            };
            eprintln!(
                "{model:>8} {:>3} {field:>5.0} deg: efficiency {:.5}, {:.2} s (runs {:.2?}), {:.0} MB",
                m.map_or("-".into(), |m| m.to_string()),
                row.efficiency,
                row.wall_s,
                row.walls,
                row.peak_rss_mb
            );
            rows.push(row);
        }
    }
    // The cell model on the default recipe's grid (sized for all five wavelengths, n = 1728,
    // against 1620 for 532 nm alone): the window is not what the comparison turns on.
    let (default_grid, _, _) = backsim(
        &a.bin,
        &work,
        &recipe(
            &root,
            "fields_deg = [0.0, 40.0, 70.0]\nwavelengths_um = [0.532, 0.450, 0.488, 0.635, 0.680]\npolarisations = \"te\"\n",
        ),
        &design,
    );
    let _ = std::fs::remove_dir_all(&work);
    // The reference per field, and the estimates around it.
    let mut refs = Vec::new();
    let mut estimates = Vec::new();
    for &field in &FIELDS {
        let sub: Vec<(usize, f64)> = rows
            .iter()
            .filter(|r| r.field == field && r.m.is_some())
            .map(|r| (r.m.unwrap(), r.efficiency))
            .collect();
        let ms: Vec<usize> = sub.iter().map(|s| s.0).collect();
        let es: Vec<f64> = sub.iter().map(|s| s.1).collect();
        let all = fit(&ms, &es)[0];
        let mut est = serde_json::Map::new();
        let join = |v: &[usize]| {
            v.iter()
                .map(|m| m.to_string())
                .collect::<Vec<_>>()
                .join("_")
        };
        est.insert(format!("fit_m{}", join(&ms)), json!(all));
        for w in sub.windows(2) {
            est.insert(
                format!("richardson_m{}_{}", w[0].0, w[1].0),
                json!(richardson(w[0].0, w[0].1, w[1].0, w[1].1)),
            );
        }
        if let Some(k) = ms.iter().position(|&m| m == 4) {
            if k >= 2 {
                est.insert(
                    format!("richardson_m{}_{}", ms[k - 2], ms[k]),
                    json!(richardson(ms[k - 2], es[k - 2], ms[k], es[k])),
                );
            }
        }
        for w in ms.windows(3).zip(es.windows(3)) {
            est.insert(format!("fit_m{}", join(w.0)), json!(fit(w.0, w.1)[0]));
        }
        // The spread: the exact three-point fits and the two-point Richardson of the two finest
        // m against the reference (the coarser two-point estimates still carry the 1 / m^4
        // term and are shown, not counted).
        let finest = format!("richardson_m{}_{}", ms[ms.len() - 2], ms[ms.len() - 1]);
        let spread = est
            .iter()
            .filter(|(k, _)| k.starts_with("fit_m") || **k == finest)
            .map(|(_, v)| (v.as_f64().unwrap() - all).abs())
            .fold(0.0, f64::max);
        est.insert("spread_max_abs".into(), json!(spread));
        refs.push(all);
        estimates.push(json!({"angle_deg": field, "reference": all, "estimates": est}));
    }
    println!(
        "{:>8} {:>3} {:>6} {:>10} {:>9} {:>10} {:>9}",
        "model", "m", "field", "efficiency", "wall s", "error", "RSS MB"
    );
    let mut table = Vec::new();
    for r in &rows {
        let k = FIELDS.iter().position(|&f| f == r.field).unwrap();
        let err = r.efficiency - refs[k];
        println!(
            "{:>8} {:>3} {:>6.0} {:>10.5} {:>9.2} {:>+10.5} {:>9.0}",
            r.model,
            r.m.map_or("-".into(), |m| m.to_string()),
            r.field,
            r.efficiency,
            r.wall_s,
            err,
            r.peak_rss_mb
        );
        table.push(json!({
            "model": r.model, "subcells": r.m, "angle_deg": r.field, "efficiency": r.efficiency,
            "wall_s": r.wall_s, "wall_s_runs": r.walls, "peak_rss_mb": r.peak_rss_mb,
            "error_vs_reference": err,
        }));
    }
    let mut checks = Vec::new();
    for (k, e) in estimates.iter().enumerate() {
        let cell = rows
            .iter()
            .find(|r| r.model == "cell" && r.field == FIELDS[k])
            .unwrap()
            .efficiency;
        let est = &e["estimates"];
        let (f234, r34) = (
            est["fit_m2_3_4"].as_f64().unwrap_or(f64::NAN),
            est["richardson_m3_4"].as_f64().unwrap_or(f64::NAN),
        );
        println!(
            "reference {:>3.0} deg: {:.5} (spread {:.1e}); from m = 2, 3, 4: fit {:.5}, Richardson(3, 4) {:.5}; cell {:.5} differs by {:+.5} / {:+.5} / {:+.5}; cell on the default 5-wavelength grid {:.5}",
            FIELDS[k],
            refs[k],
            est["spread_max_abs"].as_f64().unwrap(),
            f234,
            r34,
            cell,
            cell - refs[k],
            cell - f234,
            cell - r34,
            default_grid[k]
        );
        let within = [cell - refs[k], cell - f234, cell - r34]
            .iter()
            .all(|d| d.abs() < 0.01);
        checks.push(json!({
            "angle_deg": FIELDS[k], "cell": cell,
            "cell_minus_reference": cell - refs[k],
            "cell_minus_fit_m2_3_4": cell - f234,
            "cell_minus_richardson_m3_4": cell - r34,
            "within_0p01": within,
        }));
    }
    draw_both(
        root.join(CHART),
        (900, 620),
        &Chart {
            rows: &rows,
            reference: &refs,
        },
    )?;
    let threads = std::thread::available_parallelism().map_or(0, |n| n.get());
    metafab::io::write_json(
        root.join(JSON),
        &json!({
            "benchmark": "examples/bench_subcell.rs",
            "command": "cargo run --release --example bench_subcell -- --bin target/release/metafab --dir out/fisheye140",
            "what": "metafab backsim --ideal 7 of the default design (fisheye140), one field per process, 532 nm, TE (the ideal library is the same for TE and TM), models point, cell and the sub-cell brute force",
            "machine": format!("{threads} cores (shared with other sessions), release build"),
            "definitions": {
                "efficiency": "power within 3 x fwhm_geomean_um of the PSF peak / power through the front aperture (mtf.json)",
                "reference": "sub-cell efficiency extrapolated in m: least-squares E(m) = E_inf + A/m^2 + B/m^4 over every m run; `estimates` are two-point Richardson (b^2 E_b - a^2 E_a)/(b^2 - a^2) and exact three-point fits; spread_max_abs is the largest distance from the reference of the three-point fits and of the Richardson of the two finest m",
                "error_vs_reference": "efficiency - reference",
                "wall_s": "wall clock of the whole process (read design.json, plan, propagate, write mtf.json and figures), the fastest of 3 runs (2 where the first took 30 s or more; all in wall_s_runs)",
                "peak_rss_mb": "wait4 ru_maxrss of the process",
            },
            "grid": "the window for 532 nm alone: 1620 sites (356.4 um) a side; the sub-cell model propagates (1620 m)^2 samples at 0.22/m um",
            "rows": table,
            "references": estimates,
            "cell_against_the_extrapolation": checks,
            "cell_on_default_5_wavelength_grid": FIELDS.iter().zip(&default_grid).map(|(f, e)| json!({"angle_deg": f, "efficiency": e})).collect::<Vec<_>>(),
            "chart": "reports/backsim/cell_model_speed_accuracy.png (and .svg)",
        }),
    )?;
    Ok(())
}
