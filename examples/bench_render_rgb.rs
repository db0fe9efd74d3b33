//! The full image circle in RGB, as a user renders it: the star target over the whole field of
//! view (corners at 70 deg), every wavelength the channels see, stray light on, no noise, at
//! 2.0 um pixels with 1x and 2x render cells per pixel. Each run is its own process, so its
//! peak memory (VmHWM) is its own. At 1x the fast methods are compared with exact
//! superposition over the whole capture; at 2x, where exact superposition would take hours on
//! two cores, with exact superposition gathered at 400 sampled pixels (the estimator the
//! render's `--tolerance` uses, checked here against the full comparison at 1x), and the
//! exact method's time extrapolated from the gather's cost per pixel (labelled so). Prints a
//! table and writes `reports/bench/render_rgb.json`.
//!
//! `cargo run --release --example bench_render_rgb -- [--bank out/fisheye140/backsim]`

use metafab::progress::Progress;
use metafab::render::bank::Bank;
use metafab::render::scene::{Extent, Scene};
use metafab::render::{self, Method, RenderOptions};
use std::process::Command;
use std::time::Instant;

fn arg(name: &str, default: &str) -> String {
    let a: Vec<String> = std::env::args().collect();
    a.iter()
        .position(|x| x == name)
        .and_then(|i| a.get(i + 1).cloned())
        .unwrap_or_else(|| default.to_string())
}

fn vm_hwm_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        })
        .unwrap_or(0)
}

/// One render in this process: `--child METHOD OVS SAMPLES OUT.npy`.
fn child(bank_dir: &str) -> metafab::Result<()> {
    let method = Method::parse(&arg("--child", "low-rank"))?;
    let ovs: usize = arg("--ovs", "1").parse().expect("--ovs");
    let samples: usize = arg("--samples", "0").parse().expect("--samples");
    let out = arg("--npy", "");
    let bank = Bank::load(std::path::Path::new(bank_dir))?;
    let scene = Scene::builtin(
        "star",
        512,
        Extent::Angular {
            full_width_deg: 2.0 * 70.0 / std::f64::consts::SQRT_2,
        },
    )?;
    let opts = RenderOptions {
        method,
        oversample: ovs,
        estimate_samples: samples,
        sensor: render::sensor::SensorOptions {
            noise: false,
            ..Default::default()
        },
        ..RenderOptions::default()
    };
    let t = Instant::now();
    let cap = render::render(&bank, &scene, &opts, &Progress::hidden())?;
    let secs = t.elapsed().as_secs_f64();
    if !out.is_empty() {
        let n = cap.pixels;
        let data: Vec<f64> = (0..n * n)
            .flat_map(|i| [cap.linear[0][i], cap.linear[1][i], cap.linear[2][i]])
            .collect();
        metafab::npy::write_npy(&out, &[n, n, 3], &data)?;
    }
    println!(
        "{}",
        serde_json::json!({
            "seconds": secs, "vm_hwm_mb": vm_hwm_kb() as f64 / 1024.0, "pixels": cap.pixels,
            "settings": cap.report.method_settings, "wavelengths": cap.report.wavelengths_used,
            "estimated_error": cap.report.estimated_error,
            "estimated_error_se": cap.report.estimated_error_se,
            "estimate_seconds": cap.report.estimate_seconds,
            "closure": cap.report.power_budget.closure,
        })
    );
    Ok(())
}

fn main() -> metafab::Result<()> {
    let bank_dir = arg("--bank", "out/fisheye140/backsim");
    if std::env::args().any(|a| a == "--child") {
        return child(&bank_dir);
    }
    let exe = std::env::current_exe().expect("own path");
    let tmp = std::env::temp_dir().join(format!("bench_render_rgb_{}", std::process::id()));
    std::fs::create_dir_all(&tmp).ok();
    let run = |method: &str, ovs: usize, samples: usize, save: bool| -> serde_json::Value {
        let npy = tmp.join(format!("{method}_{ovs}_{samples}.npy"));
        let o = Command::new(&exe)
            .args(["--bank", &bank_dir, "--child", method, "--ovs"])
            .arg(ovs.to_string())
            .arg("--samples")
            .arg(samples.to_string())
            .arg("--npy")
            .arg(if save {
                npy.to_string_lossy().to_string()
            } else {
                String::new()
            })
            .output()
            .expect("child runs");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let mut v: serde_json::Value =
            serde_json::from_slice(&o.stdout).expect("child prints JSON");
        v["method"] = method.into();
        v["oversample"] = ovs.into();
        v["npy"] = npy.to_string_lossy().to_string().into();
        v
    };
    let load = |v: &serde_json::Value| -> [Vec<f64>; 3] {
        let (_, d) = metafab::npy::read_npy(v["npy"].as_str().unwrap(), 1 << 34).expect("npy");
        [0, 1, 2].map(|k| d.iter().skip(k).step_by(3).copied().collect())
    };
    let mut rows = Vec::new();
    // 1x: the full comparison, and the estimator checked against it.
    let ex = run("exact", 1, 0, true);
    let t_ex = ex["seconds"].as_f64().unwrap();
    println!(
        "1x exact: {} px, {:.1} s, {:.0} MB",
        ex["pixels"], t_ex, ex["vm_hwm_mb"]
    );
    let exact1 = load(&ex);
    rows.push(ex.clone());
    for m in ["low-rank", "blended", "ring"] {
        let mut v = run(m, 1, 400, true);
        let e = render::relative_l2(&load(&v), &exact1);
        let s = v["seconds"].as_f64().unwrap();
        println!(
            "1x {m}: {s:.1} s (x{:.1} faster), {:.0} MB, relative L2 {e:.4} (sampled estimate {:.4} +- {:.4})",
            t_ex / s,
            v["vm_hwm_mb"],
            v["estimated_error"].as_f64().unwrap_or(f64::NAN),
            v["estimated_error_se"].as_f64().unwrap_or(f64::NAN)
        );
        v["relative_l2"] = e.into();
        v["speedup"] = (t_ex / s).into();
        rows.push(v);
    }
    // 2x: the estimator, and the exact time extrapolated from the gather's cost.
    for m in ["low-rank", "blended"] {
        let v = run(m, 2, 400, false);
        let s = v["seconds"].as_f64().unwrap();
        let est = v["estimate_seconds"].as_f64().unwrap();
        let px = v["pixels"].as_u64().unwrap() as f64;
        // Exact superposition's cost: the gather's measured cost per sampled pixel times the
        // pixels (each pixel gathers what each source scatters in the full render).
        let t_exact_est = est / 400.0 * px * px;
        let t_method = s - est;
        let e = v["estimated_error"].as_f64().unwrap_or(f64::NAN);
        println!(
            "2x {m}: {} px, {t_method:.1} s (+{est:.1} s estimate), {:.0} MB, relative L2 {e:.4} +- {:.4} (sampled), exact extrapolated {t_exact_est:.0} s (x{:.0})",
            v["pixels"],
            v["vm_hwm_mb"],
            v["estimated_error_se"].as_f64().unwrap_or(f64::NAN),
            t_exact_est / t_method
        );
        let mut v = v.clone();
        v["seconds_without_estimate"] = t_method.into();
        v["exact_seconds_extrapolated"] = t_exact_est.into();
        v["speedup_extrapolated"] = (t_exact_est / t_method).into();
        rows.push(v);
    }
    // The extrapolation checked at 1x, where exact superposition ran.
    let v = &rows[1];
    let px = v["pixels"].as_u64().unwrap() as f64;
    let t1 = v["estimate_seconds"].as_f64().unwrap() / 400.0 * px * px;
    println!("1x exact extrapolated from the gather {t1:.0} s against {t_ex:.0} s measured");
    rows[0]["seconds_extrapolated_from_gather"] = t1.into();
    std::fs::remove_dir_all(&tmp).ok();
    for r in &mut rows {
        r.as_object_mut().unwrap().remove("npy");
    }
    std::fs::create_dir_all("reports/bench").ok();
    metafab::io::write_json(
        "reports/bench/render_rgb.json",
        &serde_json::json!({
            "definition": "builtin star over the whole field of view (corners at 70 deg), RGB (every wavelength the channels see), stray light on, no noise, 2.0 um pixels; relative_l2: ||I - I_exact|| / ||I_exact|| over the linear capture's three channels; estimated_error: the same from exact superposition gathered at 400 sampled pixels (+- its standard error); at 2x the exact time is extrapolated from the gather's measured cost per sampled pixel times the pixels (not run; the same extrapolation at 1x is checked against the measured exact time); seconds include the estimate, seconds_without_estimate at 2x not; seconds and vm_hwm_mb (peak resident memory) per process; same machine, same run",
            "bank": bank_dir,
            "threads": rayon::current_num_threads(),
            "rows": rows,
        }),
    )?;
    Ok(())
}
