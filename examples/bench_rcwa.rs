//! Benchmark of the RCWA solver against grcwa on the PDK's reference cell (Si post, 265 nm,
//! 220 nm pitch, in SiO2 under 735 nm of SiO2, 532 nm, normal incidence, TE).
//!
//! Accuracy = the largest error of the phase of the 130 nm and 180 nm posts relative to the
//! 80 nm post (relative phases are what a library uses and are free of each code's reference
//! plane), against our normal-vector reference at the highest harmonic count of
//! `reports/rcwa_convergence.json` (or N = 9 when that file is missing).
//!
//! `METAFAB_BENCH_PYTHON=/tmp/venv-grcwa/bin/python cargo run --release --example bench_rcwa`
//! runs grcwa (via `examples/peers/grcwa_post.py`, numpy single-threaded) in the same run;
//! without it only our side is timed. Writes `reports/bench/rcwa.json`.

use metafab::pdk::build::convergence::thread_cpu_seconds;
use metafab::pdk::build::{cell::CellModel, materials};
use metafab::rcwa::{Factorisation, Pattern, RcwaOptions};
use std::f64::consts::PI;
use std::time::Instant;

const DIAMETERS: [f64; 3] = [0.08, 0.13, 0.18];

#[derive(Debug, Clone, serde::Serialize)]
struct Config {
    code: String,
    method: String,
    orders: usize,
    seconds_per_solve: f64,
    cpu_seconds_per_solve: f64,
    phases_rad: Vec<f64>,
    transmissions: Vec<f64>,
    rel_phase_error_rad: f64,
    transmission_error: f64,
}

fn wrap(x: f64) -> f64 {
    let y = x.rem_euclid(2.0 * PI);
    if y > PI {
        y - 2.0 * PI
    } else {
        y
    }
}

fn errors(ph: &[f64], tr: &[f64], rph: &[f64], rtr: &[f64]) -> (f64, f64) {
    let mut e = 0.0f64;
    for i in 1..ph.len() {
        e = e.max(wrap((ph[i] - ph[0]) - (rph[i] - rph[0])).abs());
    }
    let t = tr
        .iter()
        .zip(rtr)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    (e, t)
}

fn ours(model: &CellModel, n: usize, f: Factorisation) -> (f64, f64, Vec<f64>, Vec<f64>) {
    let t = Instant::now();
    let c0 = thread_cpu_seconds().unwrap_or(0.0);
    let plan = model
        .plan(
            0.532,
            0.0,
            RcwaOptions {
                harmonics: n,
                factorisation: f,
            },
        )
        .expect("plan");
    let mut ph = Vec::new();
    let mut tr = Vec::new();
    for &d in &DIAMETERS {
        let r = plan.solve(Pattern::Disc { diameter_um: d }).expect("solve");
        ph.push(r.te.t0.arg());
        tr.push(r.t0_power(false));
    }
    let k = DIAMETERS.len() as f64;
    (
        t.elapsed().as_secs_f64() / k,
        (thread_cpu_seconds().unwrap_or(0.0) - c0) / k,
        ph,
        tr,
    )
}

fn main() {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let (c, post) = materials::load("si_lowloss", &root.join("pdk/materials")).expect("material");
    let model = CellModel::reference(c.key, post, 0.735);
    let media = model.media(0.532).expect("media");
    // Reference.
    let conv = std::fs::read_to_string(root.join("reports/rcwa_convergence.json"))
        .ok()
        .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok());
    let (ref_n, rph, rtr) = match conv {
        Some(v) => {
            let n = v["reference_harmonics"].as_u64().expect("n") as usize;
            let rows: Vec<&serde_json::Value> = v["rows"]
                .as_array()
                .expect("rows")
                .iter()
                .filter(|r| r["factorisation"] == "normal_vector" && r["harmonics"] == n as u64)
                .collect();
            let get = |d: f64, k: &str| {
                rows.iter()
                    .find(|r| (r["diameter_um"].as_f64().unwrap() - d).abs() < 1e-12)
                    .expect("reference diameter")[k]
                    .as_f64()
                    .unwrap()
            };
            (
                n,
                DIAMETERS
                    .iter()
                    .map(|&d| get(d, "phase_rad"))
                    .collect::<Vec<_>>(),
                DIAMETERS
                    .iter()
                    .map(|&d| get(d, "transmission"))
                    .collect::<Vec<_>>(),
            )
        }
        None => {
            let (_, _, p, t) = ours(&model, 9, Factorisation::NormalVector);
            (9, p, t)
        }
    };
    let mut configs = Vec::new();
    for f in [Factorisation::NormalVector, Factorisation::Laurent] {
        for n in 2..=8 {
            let (secs, cpu, ph, tr) = ours(&model, n, f);
            let (e, te) = errors(&ph, &tr, &rph, &rtr);
            configs.push(Config {
                code: "metafab".into(),
                method: format!("{f:?}"),
                orders: (2 * n + 1) * (2 * n + 1),
                seconds_per_solve: secs,
                cpu_seconds_per_solve: cpu,
                phases_rad: ph,
                transmissions: tr,
                rel_phase_error_rad: e,
                transmission_error: te,
            });
        }
    }
    let mut peer_note = "METAFAB_BENCH_PYTHON not set: grcwa not run".to_string();
    if let Ok(py) = std::env::var("METAFAB_BENCH_PYTHON") {
        let orders = std::env::var("METAFAB_BENCH_GRCWA_ORDERS")
            .unwrap_or_else(|_| "25,49,81,121,169,225,289,361,441".into());
        let out = std::process::Command::new(&py)
            .arg(root.join("examples/peers/grcwa_post.py"))
            .args([
                "--eps-post",
                &media.post.re.to_string(),
                &media.post.im.to_string(),
            ])
            .args(["--eps-silica", &media.surround.re.to_string()])
            .args(["--grid", "400", "--orders", &orders])
            .arg("--diameters")
            .arg(
                DIAMETERS
                    .iter()
                    .map(|d| d.to_string())
                    .collect::<Vec<_>>()
                    .join(","),
            )
            .env("OMP_NUM_THREADS", "1")
            .env("OPENBLAS_NUM_THREADS", "1")
            .env("MKL_NUM_THREADS", "1")
            .output()
            .expect("run python");
        if !out.status.success() {
            eprintln!("{}", String::from_utf8_lossy(&out.stderr));
            panic!("grcwa script failed");
        }
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("grcwa json");
        peer_note = format!(
            "{}, grid 400x400, numpy single-threaded",
            v["code"].as_str().unwrap_or("grcwa")
        );
        let rows = v["rows"].as_array().expect("rows");
        let mut by_n: std::collections::BTreeMap<u64, Vec<&serde_json::Value>> = Default::default();
        for r in rows {
            by_n.entry(r["orders"].as_u64().unwrap())
                .or_default()
                .push(r);
        }
        for (n, rs) in by_n {
            let ph: Vec<f64> = rs
                .iter()
                .map(|r| r["phase_rad"].as_f64().unwrap())
                .collect();
            let tr: Vec<f64> = rs
                .iter()
                .map(|r| r["transmission"].as_f64().unwrap())
                .collect();
            let mean =
                |k: &str| rs.iter().map(|r| r[k].as_f64().unwrap()).sum::<f64>() / rs.len() as f64;
            let (secs, cpu) = (mean("seconds_per_solve"), mean("cpu_seconds_per_solve"));
            let (e, te) = errors(&ph, &tr, &rph, &rtr);
            configs.push(Config {
                code: "grcwa".into(),
                method: "grid Laurent (circular truncation)".into(),
                orders: n as usize,
                seconds_per_solve: secs,
                cpu_seconds_per_solve: cpu,
                phases_rad: ph,
                transmissions: tr,
                rel_phase_error_rad: e,
                transmission_error: te,
            });
        }
    }
    println!("reference: metafab normal-vector N = {ref_n}; peer: {peer_note}");
    println!(
        "{:<8} {:<34} {:>6} {:>10} {:>10} {:>12} {:>9}",
        "code", "method", "orders", "wall s", "CPU s", "rel.ph.err", "T err"
    );
    for c in &configs {
        println!(
            "{:<8} {:<34} {:>6} {:>10.4} {:>10.4} {:>12.2e} {:>9.2e}",
            c.code,
            c.method,
            c.orders,
            c.seconds_per_solve,
            c.cpu_seconds_per_solve,
            c.rel_phase_error_rad,
            c.transmission_error
        );
    }
    let cheapest = |code: &str, tol: f64| {
        configs
            .iter()
            .filter(|c| c.code == code && c.rel_phase_error_rad <= tol)
            .min_by(|a, b| a.cpu_seconds_per_solve.total_cmp(&b.cpu_seconds_per_solve))
            .cloned()
    };
    let mut equal = Vec::new();
    for tol in [0.2, 0.1, 0.05, 0.02] {
        let o = cheapest("metafab", tol);
        let g = cheapest("grcwa", tol);
        let slowest_g = configs
            .iter()
            .filter(|c| c.code == "grcwa")
            .map(|c| c.cpu_seconds_per_solve)
            .fold(0.0, f64::max);
        let (ratio, note) = match (&o, &g) {
            (Some(o), Some(g)) => (
                Some(g.cpu_seconds_per_solve / o.cpu_seconds_per_solve),
                "both reach it".to_string(),
            ),
            (Some(o), None) if slowest_g > 0.0 => (
                Some(slowest_g / o.cpu_seconds_per_solve),
                "grcwa does not reach it at any order run: ratio is a lower bound".to_string(),
            ),
            _ => (None, "not available".to_string()),
        };
        println!(
            "accuracy {tol:>5} rad: metafab {} , grcwa {} -> ratio {}",
            o.as_ref()
                .map(|c| format!(
                    "{} {} orders {:.4} s",
                    c.method, c.orders, c.cpu_seconds_per_solve
                ))
                .unwrap_or("-".into()),
            g.as_ref()
                .map(|c| format!("{} orders {:.4} s", c.orders, c.cpu_seconds_per_solve))
                .unwrap_or("-".into()),
            ratio
                .map(|r| format!("{r:.1}x ({note})"))
                .unwrap_or(note.clone())
        );
        equal.push(serde_json::json!({"tolerance_rad": tol, "metafab": o, "grcwa": g, "ratio": ratio, "note": note}));
    }
    let report = serde_json::json!({
        "cell": "Si post 265 nm (si_lowloss), pitch 220 nm, SiO2 surround and 735 nm cap, fused silica substrate, air exit, 532 nm, normal incidence, TE",
        "accuracy_definition": "max over d in {130, 180} nm of |wrap((phi(d) - phi(80)) - reference)|, reference = metafab normal-vector at the reference N",
        "reference_harmonics": ref_n,
        "reference_phases_rad": rph,
        "reference_transmissions": rtr,
        "peer": peer_note,
        "machine_note": "time per solve, one thread each, same machine, same run; the equal-accuracy ratio uses CPU time of the solving thread/process (the 2-core machine is shared), wall time is listed too",
        "configs": configs,
        "equal_accuracy": equal,
    });
    let dir = root.join("reports/bench");
    std::fs::create_dir_all(&dir).expect("dir");
    metafab::io::write_json(dir.join("rcwa.json"), &report).expect("write");
}
