//! The summary table at the top of the report: every check the stages made, its value, its
//! criterion and its status (pass, fail, reported without a criterion, or not run), from the
//! stages' JSON files only.

use super::inputs::{arr, b, f, get, s, Json};
use super::page::{cell, esc, num, table};
use super::Outputs;

/// A check's status.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Pass,
    Fail,
    /// Reported; the pipeline has no pass criterion for it.
    Info,
    /// Its output is absent.
    NotRun,
}

impl Status {
    fn class(self) -> &'static str {
        match self {
            Status::Pass => "pass",
            Status::Fail => "fail",
            Status::Info => "info",
            Status::NotRun => "notrun",
        }
    }
    /// The word shown.
    pub fn word(self) -> &'static str {
        match self {
            Status::Pass => "PASS",
            Status::Fail => "FAIL",
            Status::Info => "reported",
            Status::NotRun => "not run",
        }
    }
}

/// One row of the summary.
#[derive(Debug, Clone)]
pub struct Check {
    pub name: String,
    pub source: String,
    pub value: String,
    pub criterion: String,
    pub status: Status,
}

fn not_run(name: &str, source: &str, why: String) -> Check {
    Check {
        name: name.into(),
        source: source.into(),
        value: why,
        criterion: "-".into(),
        status: Status::NotRun,
    }
}

fn pass(p: Option<bool>) -> Status {
    match p {
        Some(true) => Status::Pass,
        Some(false) => Status::Fail,
        None => Status::Info,
    }
}

/// `tolerance.json`'s yield as printed: passed, samples, and the Wilson interval's ends.
pub(super) fn yield_figures(t: &serde_json::Value) -> [String; 4] {
    let w = |k: usize| {
        get(t, &["yield", "wilson_95"])
            .and_then(|w| w.get(k))
            .and_then(|x| x.as_f64())
    };
    [
        num(f(t, &["yield", "passed"]), 0),
        num(f(t, &["yield", "samples"]), 0),
        num(w(0), 3),
        num(w(1), 3),
    ]
}

/// Every check, in pipeline order.
pub fn checks(o: &Outputs) -> Vec<Check> {
    let mut v = Vec::new();
    // Design rules.
    const DRC: &str = "drc.json";
    v.push(match o.drc.value() {
        None => not_run("design rules", DRC, o.drc.why(DRC)),
        Some(d) => {
            let rules = arr(d, "violations");
            let failed: Vec<String> = rules
                .iter()
                .filter(|r| r["count"].as_u64().unwrap_or(0) > 0)
                .map(|r| format!("{} x{}", s(r, &["rule"]).unwrap_or("?"), r["count"]))
                .collect();
            let warned = arr(d, "warnings")
                .iter()
                .filter(|r| r["count"].as_u64().unwrap_or(0) > 0)
                .count();
            Check {
                name: "design rules".into(),
                source: DRC.into(),
                value: format!(
                    "{} posts checked; {} of {} error rules violated{}; {} warning rules triggered",
                    d["posts_checked"],
                    failed.len(),
                    rules.len(),
                    if failed.is_empty() {
                        String::new()
                    } else {
                        format!(" ({})", failed.join(", "))
                    },
                    warned
                ),
                criterion: "every error rule's count is 0".into(),
                status: pass(b(d, &["pass"])),
            }
        }
    });
    // Phase error.
    const PE: &str = "phase_error.json";
    v.push(match o.phase.value() {
        None => not_run("phase error", PE, o.phase.why(PE)),
        Some(p) => Check {
            name: "phase error".into(),
            source: PE.into(),
            value: format!(
                "RMS {} rad, max {} rad, Marechal Strehl {}, {} posts unmatched",
                num(f(p, &["rms_rad"]), 3),
                num(f(p, &["max_rad"]), 3),
                num(f(p, &["marechal_strehl"]), 3),
                p["posts_unmatched"]
            ),
            criterion: "none in the pipeline (reported)".into(),
            status: Status::Info,
        },
    });
    // Stray light.
    const SL: &str = "stray_light.json";
    v.push(match o.stray.value() {
        None => not_run("stray light", SL, o.stray.why(SL)),
        Some(p) => Check {
            name: "stray light".into(),
            source: SL.into(),
            value: format!(
                "{} clear areas besides the stop; their light on the sensor {} of the stop's, inside the image circle {}",
                p["other_regions"],
                num(f(p, &["other_sensor_power_vs_stop"]), 5),
                num(f(p, &["other_image_circle_vs_stop"]), 5)
            ),
            criterion: "none in the pipeline (reported)".into(),
            status: Status::Info,
        },
    });
    // USAF and efficiency from the back-simulation.
    const MTF: &str = "backsim/mtf.json";
    v.push(match o.mtf.value() {
        None => not_run("USAF contrast (backsim)", MTF, o.mtf.why(MTF)),
        Some(m) => Check {
            name: "USAF contrast (backsim)".into(),
            source: MTF.into(),
            value: format!(
                "group {} element {} ({} lp/mm) at {} nm: contrast {} / {}",
                m["usaf"]["group"],
                m["usaf"]["element"],
                num(f(m, &["usaf", "lp_per_mm"]), 1),
                num(f(m, &["usaf", "wavelength_nm"]), 0),
                num(f(m, &["usaf", "contrast_vertical"]), 3),
                num(f(m, &["usaf", "contrast_horizontal"]), 3)
            ),
            criterion: format!("both contrasts >= {}", num(f(m, &["usaf", "criterion"]), 2)),
            status: pass(b(m, &["usaf", "pass"])),
        },
    });
    // MTF regression: the compare's file, else the run's record of it.
    const CMP: &str = "backsim/compare_mtf.json";
    v.push(match o.compare.value() {
        Some(c) => Check {
            name: "MTF regression".into(),
            source: CMP.into(),
            value: format!(
                "worst |dMTF| {} over {} cases against {}; {} missing, {} extra",
                num(f(c, &["worst"]), 4),
                arr(c, "cases").len(),
                s(c, &["baseline"]).unwrap_or("?"),
                arr(c, "missing").len(),
                arr(c, "extra").len()
            ),
            criterion: format!("worst <= {}", num(f(c, &["tolerance"]), 3)),
            status: pass(b(c, &["pass"])),
        },
        None => match o.run_stage("compare-mtf") {
            Some(st) if !st.summary.contains("skipped") => Check {
                name: "MTF regression".into(),
                source: "run.json".into(),
                value: st.summary.clone(),
                criterion: "worst |dMTF| within the run's tolerance".into(),
                status: pass(Some(st.pass)),
            },
            Some(st) => not_run("MTF regression", "run.json", st.summary.clone()),
            None => not_run("MTF regression", CMP, o.compare.why(CMP)),
        },
    });
    // The render's power budget.
    let rj = o.render_json();
    v.push(match &rj {
        None => not_run(
            "render power closure",
            "render/*/render.json",
            "no render/*/render.json".into(),
        ),
        Some((rel, r)) => {
            let worst = super::inputs::nums(&r["power_budget"], "closure")
                .into_iter()
                .fold(0.0f64, |a, c| a.max(c.abs()));
            Check {
                name: "render power closure".into(),
                source: rel.clone(),
                value: format!(
                    "{}: max |closure| {:.1e}, estimated error {} +- {}",
                    s(r, &["scene"]).unwrap_or("?"),
                    worst,
                    num(f(r, &["estimated_error"]), 4),
                    num(f(r, &["estimated_error_se"]), 4)
                ),
                criterion: "none in the pipeline (reported)".into(),
                status: Status::Info,
            }
        }
    });
    // Fabrication yield (metafab tolerance, not part of metafab run).
    const T: &str = "tolerance/tolerance.json";
    v.push(match o.tolerance.value() {
        None => not_run(
            "fabrication yield",
            T,
            format!("{} (metafab tolerance RECIPE; not part of metafab run)", o.tolerance.why(T)),
        ),
        Some(t) => {
            let [passed, samples, lo, hi] = yield_figures(t);
            Check {
                name: "fabrication yield".into(),
                source: T.into(),
                value: format!(
                    "{passed} of {samples} samples meet the recipe's spec (Wilson 95 %: {lo} to {hi}); the nominal lens {}",
                    match t.get("nominal_passes").and_then(|x| x.as_bool()) {
                        Some(true) => "meets it",
                        Some(false) => "does not meet it",
                        None => "-",
                    }
                ),
                criterion: "none in the pipeline (reported)".into(),
                status: Status::Info,
            }
        }
    });
    // Predicted image quality.
    const Q: &str = "predict/quality.json";
    v.push(match o.quality.value() {
        None => not_run("predicted image quality", Q, o.quality.why(Q)),
        Some(q) => {
            let parts: Vec<String> = arr(q, "scenes")
                .iter()
                .map(|sc| {
                    let best = arr(sc, "methods").iter().max_by(|a, b| {
                        let pa = f(a, &["quality", "psnr_db"]).unwrap_or(f64::NEG_INFINITY);
                        let pb = f(b, &["quality", "psnr_db"]).unwrap_or(f64::NEG_INFINITY);
                        pa.total_cmp(&pb)
                    });
                    format!(
                        "{} {} dB -> {} dB ({})",
                        s(sc, &["scene"]).unwrap_or("?"),
                        num(f(sc, &["capture", "psnr_db"]), 1),
                        num(best.and_then(|m| f(m, &["quality", "psnr_db"])), 1),
                        best.and_then(|m| s(m, &["method"])).unwrap_or("-")
                    )
                })
                .collect();
            Check {
                name: "predicted image quality".into(),
                source: Q.into(),
                value: format!("PSNR capture -> best restoration: {}", parts.join("; ")),
                criterion: "none in the pipeline (compare-quality against a baseline)".into(),
                status: Status::Info,
            }
        }
    });
    // The run as a whole.
    v.push(match &o.run {
        Json::Found(r) => Check {
            name: "pipeline run".into(),
            source: "run.json".into(),
            value: arr(r, "stages")
                .iter()
                .map(|st| {
                    format!(
                        "{} {}",
                        s(st, &["stage"]).unwrap_or("?"),
                        if st["pass"] == true { "ok" } else { "FAILED" }
                    )
                })
                .collect::<Vec<_>>()
                .join(", "),
            criterion: "every stage passes".into(),
            status: pass(b(r, &["pass"])),
        },
        other => not_run("pipeline run", "run.json", other.why("run.json")),
    });
    v
}

/// The summary table's HTML.
pub fn summary_html(rows: &[Check]) -> String {
    let rows: Vec<Vec<(String, String)>> = rows
        .iter()
        .map(|c| {
            vec![
                cell(&c.name),
                (c.status.class().to_string(), esc(c.status.word())),
                cell(&c.value),
                cell(&c.criterion),
                (String::new(), format!("<code>{}</code>", esc(&c.source))),
            ]
        })
        .collect();
    table(&["check", "status", "value", "criterion", "source"], &rows)
}
