//! The stability of the restorers on the reference lens: PSNR against the regularisation and
//! against the noise level for each method, and where each fails (a point fails when its PSNR
//! is below the flat-fielded capture's at the same sensor: the restoration then does worse
//! than no restoration at all).
//!
//! The case is `metafab predict`'s (`restore::predict::run`): the bar target
//! (`builtin:bars`, 256 scene pixels over 40 deg full width) rendered through the bank with
//! 2 um pixels (the default low-rank render, noise on, seed 1), the restorers' model built on
//! the crop's footprint only, each restoration and the flat-fielded capture measured against
//! the ideal image on the crop (`Layout::measure`: PSNR and SSIM, white = 1).
//!
//! * A. Regularisation at the default sensor (full well 10 000 e-, brightest pixel at 0.9 of
//!   it, read noise 2.5 e-, 8 bits):
//!   - wiener and multi-wiener with the noise-to-signal ratio the noise model gives scaled by
//!     `nsr_scale` = 10^k, k = -4, -3.5, ..., 2 (the default is 1);
//!   - rl and tv-rl run for a fixed number of iterations, 1, 2, 4, ..., 64 (discrepancy stop
//!     off: early stopping is Richardson-Lucy's regularisation; 128 is left out to keep the
//!     run near 5 minutes), and once with the defaults (the discrepancy principle picks the
//!     count, at most 25);
//!   - tv-rl at the discrepancy stop with `tv_lambda` in {0, 5e-4, 2e-3 (default), 8e-3, 3e-2}.
//!
//!   The same Wiener sweeps and rl over 1 ... 32 iterations at the noisiest sensor of part B
//!   (full well 300 e-), where noise amplification and semi-convergence show.
//! * B. Noise level: full well 300 to 100 000 e- (shot-noise SNR at white ~ sqrt(0.9 x full
//!   well)), everything else default, each method at its defaults, and the capture.
//!
//! Prints the table, writes `reports/restore/stability.json` (every point) and the figure
//! `reports/restore/stability.{png,svg}`: PSNR against log10 of the regularisation parameter
//! at 10 000 e- and at 300 e-, and PSNR against full well.
//!
//! `METAFAB_BANK=/path/to/out/fisheye140/backsim cargo run --release --example
//! restore_stability -- [--bank DIR] [--out reports/restore]` (the bank: `--bank`, else
//! `$METAFAB_BANK`, else `out/fisheye140/backsim`). About 3 to 5 minutes on 2 shared cores
//! (the fixed-iteration Richardson-Lucy runs are most of it; 128 iterations would add about
//! 100 s).

use metafab::plot::{draw_both, plot_err, Drawable};
use metafab::progress::Progress;
use metafab::render::bank::Bank;
use metafab::render::field::HeightCurve;
use metafab::render::model::{self, Model, ModelOptions};
use metafab::render::scene::Scene;
use metafab::render::{self, RenderOptions};
use metafab::restore::methods::{flat_fielded, restore, Method, RestoreOptions};
use metafab::restore::noise::NoiseModel;
use metafab::restore::predict::{dn_per_power, load_scene, noise_of, SceneSpec};
use metafab::restore::quality::{Layout, Quality};
use plotters::prelude::*;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

const SCENE: &str = "builtin:bars";
const SCENE_PIXELS: usize = 256;
const EXTENT_DEG: f64 = 40.0;
const PIXEL_UM: f64 = 2.0;
const ITERATIONS: [usize; 7] = [1, 2, 4, 8, 16, 32, 64];
const NOISY_FULL_WELL: f64 = 300.0;
const NOISY_ITERATIONS: [usize; 6] = [1, 2, 4, 8, 16, 32];
const TV_LAMBDAS: [f64; 5] = [0.0, 5e-4, 2e-3, 8e-3, 3e-2];
const FULL_WELLS: [f64; 6] = [300.0, 1000.0, 3000.0, 10_000.0, 30_000.0, 100_000.0];

fn arg(name: &str) -> Option<String> {
    let a: Vec<String> = std::env::args().collect();
    a.iter()
        .position(|x| x == name)
        .and_then(|i| a.get(i + 1).cloned())
}

/// One rendered capture with its model, ideal image and layout (as `predict::run` builds
/// them).
struct Case {
    model: Model,
    y: [Vec<f64>; 3],
    ideal: [Vec<f64>; 3],
    layout: Layout,
    noise: NoiseModel,
    capture: Quality,
    render_seconds: f64,
    model_seconds: f64,
}

fn prepare(bank: &Bank, scene: &Scene, ro: &RenderOptions) -> metafab::Result<Case> {
    let mo = ModelOptions::default();
    let tr = Instant::now();
    let cap = render::render(bank, scene, ro, &Progress::hidden())?;
    let render_seconds = tr.elapsed().as_secs_f64();
    let tm = Instant::now();
    let n = cap.pixels;
    let dpp = dn_per_power(cap.report.electrons_per_unit_power, &ro.sensor);
    let full = model::build(bank, n, ro.pixel_um, scene.theta_max(), dpp, &mo)?;
    let ref_row = &bank.psfs[bank.wavelength(532.0).unwrap_or(0)];
    let row = &bank.psfs[bank.wavelength(full.reference_nm).expect("bank wavelength")];
    let curve =
        HeightCurve::new(row).unwrap_or_else(|| HeightCurve::new(ref_row).expect("heights rise"));
    // Only the footprint the figures need (the crop and a kernel's reach around it), as
    // `predict::run` restores: a smaller centred grid is the same geometry.
    let crop = Layout::new(scene, &curve, &full).side;
    let want = (crop + 2 * (full.half + 8)).next_multiple_of(2);
    let m = if want < n {
        model::build(bank, want, ro.pixel_um, scene.theta_max(), dpp, &mo)?
    } else {
        full
    };
    let nr = m.pixels;
    let off = (n - nr) / 2;
    let cut = |c: &Vec<u16>| -> Vec<f64> {
        (0..nr * nr)
            .map(|i| c[(off + i / nr) * n + off + i % nr] as f64)
            .collect()
    };
    let y = [cut(&cap.dn[0]), cut(&cap.dn[1]), cut(&cap.dn[2])];
    let ideal = m.ideal(bank, scene, &ro.spectra);
    let layout = Layout::new(scene, &curve, &m);
    let capture = layout.measure(&flat_fielded(&m, &y), &ideal, nr)?;
    Ok(Case {
        model: m,
        y,
        ideal,
        layout,
        noise: noise_of(&ro.sensor),
        capture,
        render_seconds,
        model_seconds: tm.elapsed().as_secs_f64(),
    })
}

/// One measured point.
#[derive(Clone)]
struct Point {
    part: &'static str,
    method: &'static str,
    parameter: &'static str,
    value: f64,
    full_well_e: f64,
    psnr_db: f64,
    ssim: f64,
    seconds: f64,
    capture_psnr_db: f64,
    /// Richardson-Lucy: iterations per channel (R, G, B) and whether the discrepancy
    /// principle stopped each.
    iterations: Option<[usize; 3]>,
    by_discrepancy: Option<[bool; 3]>,
    default: bool,
    warnings: Vec<String>,
}

impl Point {
    fn fails(&self) -> bool {
        self.psnr_db.is_nan() || self.psnr_db < self.capture_psnr_db
    }
    fn json(&self) -> Value {
        json!({
            "part": self.part,
            "method": self.method,
            "parameter": self.parameter,
            "value": self.value,
            "full_well_e": self.full_well_e,
            "psnr_db": self.psnr_db,
            "ssim": self.ssim,
            "seconds": self.seconds,
            "capture_psnr_db": self.capture_psnr_db,
            "fails": self.fails(),
            "default": self.default,
            "iterations": self.iterations,
            "stopped_by_discrepancy": self.by_discrepancy,
            "warnings": self.warnings,
        })
    }
}

struct Run<'a> {
    bank: &'a Bank,
    ro: &'a RenderOptions,
}

impl Run<'_> {
    fn point(
        &self,
        case: &Case,
        part: &'static str,
        parameter: &'static str,
        value: f64,
        o: &RestoreOptions,
        default: bool,
    ) -> metafab::Result<Point> {
        let r = restore(
            self.bank,
            &case.model,
            &self.ro.spectra,
            &case.noise,
            &case.y,
            o,
        )?;
        // A measure that fails (a non-finite restoration) is a failed point, not a failed run.
        let (psnr_db, ssim) = match case
            .layout
            .measure(&r.ideal, &case.ideal, case.model.pixels)
        {
            Ok(q) => (q.psnr_db, q.ssim),
            Err(_) => (f64::NAN, f64::NAN),
        };
        let it: Vec<usize> = r.channels.iter().filter_map(|c| c.iterations).collect();
        let by: Vec<bool> = r
            .channels
            .iter()
            .filter_map(|c| c.stopped_by_discrepancy)
            .collect();
        // At the discrepancy stop the value is the mean iteration count over the channels.
        let value = if parameter == "discrepancy_stop" && it.len() == 3 {
            it.iter().sum::<usize>() as f64 / 3.0
        } else {
            value
        };
        let p = Point {
            part,
            method: o.method.name(),
            parameter,
            value,
            full_well_e: self.ro.sensor.full_well_e,
            psnr_db,
            ssim,
            seconds: r.seconds,
            capture_psnr_db: case.capture.psnr_db,
            iterations: (it.len() == 3).then(|| [it[0], it[1], it[2]]),
            by_discrepancy: (by.len() == 3).then(|| [by[0], by[1], by[2]]),
            default,
            warnings: r.warnings,
        };
        print_row(&p);
        Ok(p)
    }
}

fn print_header() {
    println!(
        "{:<14} {:>9} {:<13} {:<16} {:>10} {:>9} {:>7} {:>8} {:>6}  iterations R G B (*: discrepancy stop)",
        "part", "full well", "method", "parameter", "value", "PSNR dB", "SSIM", "time s", "fails"
    );
}

fn print_row(p: &Point) {
    let it = p.iterations.map_or(String::new(), |i| {
        let by = p.by_discrepancy.unwrap_or([false; 3]);
        let s: Vec<String> = i
            .iter()
            .zip(by)
            .map(|(n, b)| format!("{n}{}", if b { "*" } else { "" }))
            .collect();
        s.join(" ")
    });
    println!(
        "{:<14} {:>9} {:<13} {:<16} {:>10} {:>9.2} {:>7.4} {:>8.2} {:>6}  {}{}",
        p.part,
        p.full_well_e,
        p.method,
        p.parameter,
        format!("{:.4e}", p.value),
        p.psnr_db,
        p.ssim,
        p.seconds,
        if p.fails() { "FAILS" } else { "" },
        it,
        if p.default { "  (default)" } else { "" }
    );
}

/// The method's colour in every panel.
fn colour(method: &str) -> RGBColor {
    match method {
        "wiener" => RGBColor(31, 119, 180),
        "multi-wiener" => RGBColor(214, 39, 40),
        "rl" => RGBColor(44, 160, 44),
        "tv-rl" => RGBColor(255, 127, 14),
        _ => RGBColor(148, 103, 189),
    }
}

struct Line {
    name: String,
    colour: RGBColor,
    points: Vec<(f64, f64)>,
    /// Reference lines (the capture): dashed, without markers.
    dashed: bool,
    /// Default settings, drawn as large circles ringed in black.
    defaults: Vec<(f64, f64)>,
}

struct Panel {
    title: String,
    x_label: String,
    log_x: bool,
    lines: Vec<Line>,
}

fn range(v: impl Iterator<Item = f64>, lo_pad: f64, hi_pad: f64) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let d = (hi - lo).max(1e-9);
    (lo - lo_pad * d, hi + hi_pad * d)
}

/// Draw `lines` on a chart of either x scale; the legend goes in the headroom at the top.
fn draw_lines<'a, DB, X>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, plotters::coord::types::RangedCoordf64>>,
    lines: &[Line],
) -> metafab::Result<()>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64>,
{
    for l in lines {
        let c = l.colour;
        let pts: Vec<(f64, f64)> = l
            .points
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        let a = if l.dashed {
            chart
                .draw_series(DashedLineSeries::new(pts.clone(), 8, 5, c.stroke_width(2)))
                .map_err(plot_err)?
        } else {
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(plot_err)?
        };
        let dashed = l.dashed;
        // A legend sample in two segments: joined for a line, apart for a dashed one.
        let gap = if dashed { 4 } else { 0 };
        a.label(l.name.clone()).legend(move |(x, y)| {
            EmptyElement::at((x, y))
                + PathElement::new(vec![(0, 0), (8, 0)], c.stroke_width(2))
                + PathElement::new(vec![(8 + gap, 0), (20, 0)], c.stroke_width(2))
        });
        if !l.dashed {
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))
                .map_err(plot_err)?;
        }
    }
    let defaults: Vec<((f64, f64), RGBColor)> = lines
        .iter()
        .flat_map(|l| l.defaults.iter().map(move |&p| (p, l.colour)))
        .filter(|(p, _)| p.0.is_finite() && p.1.is_finite())
        .collect();
    if !defaults.is_empty() {
        chart
            .draw_series(defaults.iter().map(|&(p, c)| Circle::new(p, 7, c.filled())))
            .map_err(plot_err)?
            .label("default setting")
            .legend(|(x, y)| Circle::new((x + 10, y), 6, BLACK.stroke_width(2)));
        chart
            .draw_series(
                defaults
                    .iter()
                    .map(|&(p, _)| Circle::new(p, 7, BLACK.stroke_width(2))),
            )
            .map_err(plot_err)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(plot_err)?;
    Ok(())
}

const Y_LABEL: &str = "PSNR against the ideal image (dB)";

impl Panel {
    fn draw_on<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> metafab::Result<()> {
        let all = || {
            self.lines
                .iter()
                .flat_map(|l| l.points.iter().chain(&l.defaults))
                .filter(|p| p.0.is_finite() && p.1.is_finite())
        };
        // Headroom above the data for the legend (one line of it per 4 % of the height).
        let entries = self.lines.len() + 1;
        let (y0, y1) = range(all().map(|p| p.1), 0.05, 0.06 + 0.055 * entries as f64);
        let mut b = ChartBuilder::on(area);
        b.caption(&self.title, ("sans-serif", 17))
            .margin(14)
            .x_label_area_size(48)
            .y_label_area_size(64);
        if self.log_x {
            let (lo, hi) = all().fold((f64::INFINITY, 0.0f64), |(a, c), p| {
                (a.min(p.0), c.max(p.0))
            });
            let mut chart = b
                .build_cartesian_2d((lo / 1.3..hi * 1.3).log_scale(), y0..y1)
                .map_err(plot_err)?;
            chart
                .configure_mesh()
                .x_desc(&self.x_label)
                .y_desc(Y_LABEL)
                .x_label_formatter(&|v| format!("{v:.0}"))
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(plot_err)?;
            draw_lines(&mut chart, &self.lines)
        } else {
            let (x0, x1) = range(all().map(|p| p.0), 0.04, 0.04);
            let mut chart = b.build_cartesian_2d(x0..x1, y0..y1).map_err(plot_err)?;
            chart
                .configure_mesh()
                .x_desc(&self.x_label)
                .y_desc(Y_LABEL)
                .x_label_formatter(&|v| format!("{v:.1}"))
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(plot_err)?;
            draw_lines(&mut chart, &self.lines)
        }
    }
}

struct Figure {
    panels: Vec<Panel>,
}

impl Drawable for Figure {
    fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> metafab::Result<()> {
        let parts = area.split_evenly((1, self.panels.len()));
        for (p, a) in self.panels.iter().zip(&parts) {
            p.draw_on(a)?;
        }
        Ok(())
    }
}

/// The regularisation sweeps on one capture: Wiener and multi-Wiener over the NSR scale,
/// Richardson-Lucy (and, with `tv`, TV-RL and its lambda) over fixed iteration counts and at
/// the defaults (the discrepancy stop).
fn regularisation(
    run: &Run,
    case: &Case,
    iterations: &[usize],
    tv: bool,
    points: &mut Vec<Point>,
) -> metafab::Result<()> {
    let defaults = RestoreOptions::default();
    for method in [Method::Wiener, Method::MultiWiener] {
        for k in 0..=12 {
            let s = 10f64.powf(-4.0 + 0.5 * k as f64);
            let o = RestoreOptions {
                method,
                nsr_scale: s,
                ..defaults.clone()
            };
            let p = run.point(case, "regularisation", "nsr_scale", s, &o, k == 8)?;
            points.push(p);
        }
    }
    let rls: &[Method] = if tv {
        &[Method::Rl, Method::TvRl]
    } else {
        &[Method::Rl]
    };
    for &method in rls {
        for &it in iterations {
            let o = RestoreOptions {
                method,
                max_iterations: it,
                discrepancy_stop: false,
                ..defaults.clone()
            };
            let p = run.point(case, "regularisation", "iterations", it as f64, &o, false)?;
            points.push(p);
        }
        // The defaults: the discrepancy principle picks the count (value: the mean over the
        // channels; per channel in `iterations`).
        let o = RestoreOptions {
            method,
            ..defaults.clone()
        };
        let p = run.point(
            case,
            "regularisation",
            "discrepancy_stop",
            f64::NAN,
            &o,
            true,
        )?;
        points.push(p);
    }
    if !tv {
        return Ok(());
    }
    for &l in &TV_LAMBDAS {
        // lambda 0 is plain RL exactly (the TV term vanishes from the denominator), and the
        // default lambda is tv-rl's discrepancy-stop run: both are reused, not rerun.
        let same = if l == 0.0 {
            Some("rl")
        } else if l == defaults.tv_lambda {
            Some("tv-rl")
        } else {
            None
        };
        if let Some(m) = same {
            let mut p = points
                .iter()
                .rev()
                .find(|p| p.method == m && p.parameter == "discrepancy_stop")
                .expect("discrepancy-stop run")
                .clone();
            p.method = "tv-rl";
            p.parameter = "tv_lambda";
            p.value = l;
            p.default = l == defaults.tv_lambda;
            print_row(&p);
            points.push(p);
            continue;
        }
        let o = RestoreOptions {
            method: Method::TvRl,
            tv_lambda: l,
            ..defaults.clone()
        };
        points.push(run.point(case, "regularisation", "tv_lambda", l, &o, false)?);
    }
    Ok(())
}

/// The regularisation panel of the points at full well `fw`.
fn regularisation_panel(points: &[Point], fw: f64, capture_db: f64, tv: bool) -> Panel {
    let sel = |m: &str, par: &str| -> Vec<&Point> {
        points
            .iter()
            .filter(|p| {
                p.part == "regularisation"
                    && p.full_well_e == fw
                    && p.method == m
                    && p.parameter == par
            })
            .collect()
    };
    let log = |p: &&Point| (p.value.log10(), p.psnr_db);
    let mut lines = Vec::new();
    for m in ["wiener", "multi-wiener"] {
        let s = sel(m, "nsr_scale");
        lines.push(Line {
            name: format!("{m} (x: NSR scale)"),
            colour: colour(m),
            points: s.iter().map(log).collect(),
            dashed: false,
            defaults: s.iter().filter(|p| p.default).map(log).collect(),
        });
    }
    for m in if tv {
        &["rl", "tv-rl"][..]
    } else {
        &["rl"][..]
    } {
        lines.push(Line {
            name: format!("{m} (x: iterations)"),
            colour: colour(m),
            points: sel(m, "iterations").iter().map(log).collect(),
            dashed: false,
            defaults: sel(m, "discrepancy_stop").iter().map(log).collect(),
        });
    }
    if tv {
        let s = sel("tv-rl", "tv_lambda");
        lines.push(Line {
            name: "tv-rl at the discrepancy stop (x: TV lambda; 0 off the axis)".to_string(),
            colour: colour("tv-lambda"),
            points: s.iter().filter(|p| p.value > 0.0).map(log).collect(),
            dashed: false,
            defaults: s.iter().filter(|p| p.default).map(log).collect(),
        });
    }
    lines.push(Line {
        name: "capture (flat-fielded, unrestored)".to_string(),
        colour: BLACK,
        points: vec![(-4.0, capture_db), (2.0, capture_db)],
        dashed: true,
        defaults: Vec::new(),
    });
    Panel {
        title: format!("{SCENE}, {EXTENT_DEG} deg: PSNR against regularisation, full well {fw} e-"),
        x_label: "log10 of the parameter: Wiener NSR scale (model: 0), RL iterations, TV lambda"
            .to_string(),
        log_x: false,
        lines,
    }
}

fn main() -> metafab::Result<()> {
    let t0 = Instant::now();
    let bank_dir = arg("--bank")
        .or_else(|| std::env::var("METAFAB_BANK").ok())
        .unwrap_or_else(|| "out/fisheye140/backsim".to_string());
    let out = PathBuf::from(arg("--out").unwrap_or_else(|| "reports/restore".to_string()));
    let bank = Bank::load(Path::new(&bank_dir))?;
    let half_fov = bank.fields_deg.last().copied().unwrap_or(70.0);
    let scene = load_scene(
        &SceneSpec {
            name: SCENE.to_string(),
            extent_deg: Some(EXTENT_DEG),
        },
        SCENE_PIXELS,
        half_fov,
    )?;
    let base = RenderOptions {
        pixel_um: PIXEL_UM,
        ..Default::default()
    };
    let with_full_well = |fw: f64| RenderOptions {
        sensor: render::sensor::SensorOptions {
            full_well_e: fw,
            ..base.sensor.clone()
        },
        ..base.clone()
    };
    let defaults = RestoreOptions::default();
    let mut points: Vec<Point> = Vec::new();
    // The captures prepared, by full well.
    let mut cases: Vec<(f64, Case)> = Vec::new();
    let prepared = |fw: f64, cases: &mut Vec<(f64, Case)>| -> metafab::Result<usize> {
        if let Some(i) = cases.iter().position(|c| c.0 == fw) {
            return Ok(i);
        }
        let c = prepare(&bank, &scene, &with_full_well(fw))?;
        println!(
            "full well {fw} e-: restored grid {} px, crop {} px, render {:.1} s, model {:.1} s; capture (flat-fielded) PSNR {:.2} dB, SSIM {:.4}",
            c.model.pixels, c.layout.side, c.render_seconds, c.model_seconds, c.capture.psnr_db, c.capture.ssim
        );
        cases.push((fw, c));
        Ok(cases.len() - 1)
    };
    println!("{SCENE}, {SCENE_PIXELS} scene px over {EXTENT_DEG} deg, {PIXEL_UM} um pixels");

    // A. Regularisation at the default sensor, and (Wiener and RL) at the noisiest one.
    let fw0 = base.sensor.full_well_e;
    let i0 = prepared(fw0, &mut cases)?;
    print_header();
    let ro0 = with_full_well(fw0);
    let run = Run {
        bank: &bank,
        ro: &ro0,
    };
    regularisation(&run, &cases[i0].1, &ITERATIONS, true, &mut points)?;
    let i1 = prepared(NOISY_FULL_WELL, &mut cases)?;
    print_header();
    let ro1 = with_full_well(NOISY_FULL_WELL);
    let run = Run {
        bank: &bank,
        ro: &ro1,
    };
    regularisation(&run, &cases[i1].1, &NOISY_ITERATIONS, false, &mut points)?;

    // B. Noise level: each method at its defaults (a point part A already ran on the same
    // capture is reused).
    for &fw in &FULL_WELLS {
        let i = prepared(fw, &mut cases)?;
        print_header();
        let ro = with_full_well(fw);
        let run = Run {
            bank: &bank,
            ro: &ro,
        };
        for method in Method::ALL {
            let done = points
                .iter()
                .find(|p| {
                    p.part == "regularisation"
                        && p.default
                        && p.full_well_e == fw
                        && p.method == method.name()
                        && p.parameter != "tv_lambda"
                })
                .cloned();
            let p = match done {
                Some(mut p) => {
                    p.part = "noise";
                    p.parameter = "full_well_e";
                    p.value = fw;
                    print_row(&p);
                    p
                }
                None => {
                    let o = RestoreOptions {
                        method,
                        ..defaults.clone()
                    };
                    run.point(&cases[i].1, "noise", "full_well_e", fw, &o, true)?
                }
            };
            points.push(p);
        }
    }

    // Where each method fails.
    let mut failures = Vec::new();
    println!("points below the capture's PSNR:");
    for m in Method::ALL.iter().map(Method::name) {
        let bad: Vec<String> = points
            .iter()
            .filter(|p| p.method == m && p.fails())
            .map(|p| {
                format!(
                    "{} {:.3e} (full well {})",
                    p.parameter, p.value, p.full_well_e
                )
            })
            .collect();
        println!(
            "  {m}: {}",
            if bad.is_empty() {
                "none".to_string()
            } else {
                bad.join(", ")
            }
        );
        failures.push(json!({"method": m, "fails_at": bad}));
    }

    // The best point of each sweep.
    let mut best = Vec::new();
    println!("best point of each sweep:");
    for &fw in &[fw0, NOISY_FULL_WELL] {
        for m in Method::ALL.iter().map(Method::name) {
            for par in ["nsr_scale", "iterations", "tv_lambda"] {
                let b = points
                    .iter()
                    .filter(|p| {
                        p.part == "regularisation"
                            && p.full_well_e == fw
                            && p.method == m
                            && p.parameter == par
                    })
                    .filter(|p| p.psnr_db.is_finite())
                    .max_by(|a, b| a.psnr_db.total_cmp(&b.psnr_db));
                if let Some(b) = b {
                    println!(
                        "  full well {fw}: {m} {par} {:.3e}: PSNR {:.2} dB, SSIM {:.4}",
                        b.value, b.psnr_db, b.ssim
                    );
                    best.push(json!({"full_well_e": fw, "method": m, "parameter": par, "value": b.value, "psnr_db": b.psnr_db, "ssim": b.ssim}));
                }
            }
        }
    }

    // The figure: regularisation at the default sensor and at the noisiest, then noise.
    let capture_of = |fw: f64| {
        cases
            .iter()
            .find(|c| c.0 == fw)
            .map_or(f64::NAN, |c| c.1.capture.psnr_db)
    };
    let mut noise_lines: Vec<Line> = Method::ALL
        .iter()
        .map(Method::name)
        .map(|m| Line {
            name: format!("{m} (defaults)"),
            colour: colour(m),
            points: points
                .iter()
                .filter(|p| p.part == "noise" && p.method == m)
                .map(|p| (p.value, p.psnr_db))
                .collect(),
            dashed: false,
            defaults: Vec::new(),
        })
        .collect();
    noise_lines.push(Line {
        name: "capture (flat-fielded, unrestored)".to_string(),
        colour: BLACK,
        points: FULL_WELLS.iter().map(|&f| (f, capture_of(f))).collect(),
        dashed: true,
        defaults: Vec::new(),
    });
    let fig = Figure {
        panels: vec![
            regularisation_panel(&points, fw0, capture_of(fw0), true),
            regularisation_panel(&points, NOISY_FULL_WELL, capture_of(NOISY_FULL_WELL), false),
            Panel {
                title: "PSNR against noise, each method at its defaults".to_string(),
                x_label: "sensor full well (electrons; brightest pixel at 0.9 of it)".to_string(),
                log_x: true,
                lines: noise_lines,
            },
        ],
    };
    let files = draw_both(out.join("stability"), (2250, 760), &fig)?;
    let seconds = t0.elapsed().as_secs_f64();
    let c0 = &cases[i0].1;
    let report = json!({
        "bank": bank_dir,
        "scene": SCENE,
        "scene_pixels": SCENE_PIXELS,
        "extent_deg": EXTENT_DEG,
        "pixel_um": PIXEL_UM,
        "restored_pixels": c0.model.pixels,
        "crop_pixels": c0.layout.side,
        "sensor_default": {
            "full_well_e": base.sensor.full_well_e,
            "exposure": base.sensor.exposure,
            "read_noise_e": base.sensor.read_noise_e,
            "bits": base.sensor.bits,
            "seed": base.sensor.seed,
        },
        "restore_defaults": {
            "nsr_scale": defaults.nsr_scale,
            "rank": defaults.rank,
            "energy_tol": defaults.energy_tol,
            "max_iterations": defaults.max_iterations,
            "tv_lambda": defaults.tv_lambda,
            "subtract_stray": defaults.subtract_stray,
            "discrepancy_stop": defaults.discrepancy_stop,
        },
        "captures": cases.iter().map(|(fw, c)| json!({
            "full_well_e": fw,
            "psnr_db": c.capture.psnr_db,
            "ssim": c.capture.ssim,
            "render_seconds": c.render_seconds,
            "model_seconds": c.model_seconds,
        })).collect::<Vec<_>>(),
        "points": points.iter().map(Point::json).collect::<Vec<_>>(),
        "failures": failures,
        "best": best,
        "seconds": seconds,
        "definitions": {
            "psnr_db": "Layout::measure: 10 log10(1 / MSE) over the crop and the three channels, against the ideal image (white = 1)",
            "ssim": "Layout::measure: Wang et al. 2004, mean over the channels",
            "capture": "the flat-fielded capture (DN / F), unrestored, at the same sensor: the reference line",
            "fails": "the point's PSNR is below the capture's at the same sensor (or is not finite)",
            "nsr_scale": "multiplies the noise-to-signal ratio the noise model gives (Wiener, multi-Wiener; the default is 1)",
            "iterations": "Richardson-Lucy run for exactly this many iterations (discrepancy stop off)",
            "discrepancy_stop": "the defaults: stopped by the discrepancy principle, at most max_iterations (25); value: the mean iteration count over R, G, B (per channel in iterations, stopped_by_discrepancy false where the cap stopped it)",
            "tv_lambda": "tv-rl at the discrepancy stop with this TV weight; lambda 0 is plain RL exactly and is rl's discrepancy-stop run, the default lambda is tv-rl's",
            "full_well_e": "each method at its defaults on a capture with this full well (brightest pixel at 0.9 of it); points part A ran on the same capture (full well 10000 and 300 e-) are reused",
            "seconds": "the restoration's own time (restore::methods::restore), not the render; wall time on a shared 2-core machine",
            "dropped": "128 iterations at the default sensor (about 100 s for rl and tv-rl together) were left out to keep the run near 5 minutes",
        },
    });
    std::fs::create_dir_all(&out).map_err(|e| metafab::Error::io(&out, e))?;
    let json_path = out.join("stability.json");
    metafab::io::write_json(&json_path, &report)?;
    println!(
        "wrote {} and {} in {seconds:.0} s",
        json_path.display(),
        files
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}
