//! Our shift-invariant restorers (`restore::wiener`, `restore::rl`) against scikit-image's
//! `wiener` and `richardson_lucy` on the same case, in the same run: the astronaut photograph
//! (grey, [0, 1], 256 px; 512 and 1024 tile it with mirrored copies), blurred by periodic convolution with
//! a 15 x 15 Gaussian of sigma 1.5 px, exposed at 1000 electrons at white (full well 1250 e-,
//! read noise 3 e-, 12 bits: Poisson + Gaussian + quantisation, seeded) and scaled back so
//! white is 1. Prints a table, writes `reports/bench/restore_skimage.json`.
//!
//! Rows (ours against skimage):
//! * wiener: our filter with the noise variance of the noise model and the restorers' own
//!   scene spectrum fitted to the capture (`restore::prior::fit`: A / (f^2 + f0^2)), against
//!   skimage at the balance that puts its Laplacian regulariser equal to ours at our filter's
//!   crossover frequency (on the fx axis, where |H|^2 = sigma^2 / P: both filters then have
//!   half the inverse's gain there).
//! * wiener auto: both self-tuned, nothing set by hand: ours with the noise model's variance
//!   and the fitted spectrum, the fit timed too, against skimage's `unsupervised_wiener` (its
//!   Gibbs sampler over the noise and prior precisions; seeded).
//! * wiener planned: ours planned once (the kernel's spectrum), only `apply` timed, as for a
//!   stack of captures through one PSF; against the same skimage call as the wiener row.
//! * wiener oracle: ours with the true scene's periodogram as its spectrum, against skimage at
//!   the balance of a 25-point sweep (x1e-3 to x1e3 of the matched one) with the least error
//!   against the truth. Both use the ground truth.
//! * rl 30: 30 iterations each (skimage with clip=False; it starts from 0.5 and convolves with
//!   zero padding, `mode='same'`, where ours is periodic: the interior PSNR leaves out a
//!   32-pixel border).
//! * rl discrepancy: ours stopped by the discrepancy principle on the noise model's per-pixel
//!   variance; skimage run for the same number of iterations (it has no stopping rule).
//! * rl equal psnr: the same run of ours against skimage at the first iteration count of a
//!   sweep whose interior PSNR reaches ours (the time to equal accuracy; the truth picks the
//!   count, as it picks the oracle balance).
//!
//! Timed: the restorer from capture and kernel to the estimate (ours: `Wiener::new` +
//! `apply`, `Convolution::new` + `richardson_lucy`; skimage: the one call), median of the same
//! repeats on both sides (at most 3 for skimage's slow `unsupervised_wiener` and the
//! equal-PSNR call), wall time (the ratio column) and process CPU time (steadier on a
//! shared machine; the CPU ratio column); estimating the spectrum and the balance is not
//! timed, except in the wiener auto row. Both sides are single-threaded (rustfft; numpy / scipy.fft without workers) and keep
//! freed memory for reuse (ours by `metafab::alloc::keep_freed_memory`, as the binary does;
//! the peer by the same `GLIBC_TUNABLES`). Ours
//! runs twice, its transforms in f64 and in f32 (`restore::wiener::Precision`), each row
//! against the same skimage call.
//!
//! `METAFAB_PYTHON=/tmp/skv/bin/python cargo run --release --example bench_restore`
//! (interpreter from `METAFAB_PYTHON`, else `SKIMAGE_PYTHON`, else `python3`; without
//! scikit-image our rows are still written, with `peer: null`).

use metafab::fft2::Fft2;
use metafab::npy::{read_npy, write_npy};
use metafab::restore::metrics::psnr::psnr;
use metafab::restore::metrics::Plane;
use metafab::restore::noise::NoiseModel;
use metafab::restore::rl::{richardson_lucy, Convolution, RlOptions};
use metafab::restore::wiener::{frequency, Precision, Wiener};
use num_complex::Complex64;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal, Poisson};
use serde_json::{json, Value};
use std::path::Path;
use std::time::Instant;

const SIZES: [usize; 3] = [256, 512, 1024];
const KSIDE: usize = 15;
const SIGMA_PX: f64 = 1.5;
const PEAK_E: f64 = 1000.0;
const FULL_WELL_E: f64 = 1250.0;
const READ_E: f64 = 3.0;
const BITS: u32 = 12;
const SEED: u64 = 20260;
const RL_ITERATIONS: usize = 30;
const BORDER: usize = 32;
/// The iteration counts skimage's Richardson-Lucy is tried at, in order, to find the first that
/// reaches our discrepancy stop's interior PSNR (it stops early once reached or past its peak).
const RL_SWEEP: [usize; 14] = [4, 6, 8, 10, 12, 15, 20, 25, 30, 40, 50, 70, 100, 150];

/// The astronaut in grey ([0, 1]), `s x s` (a multiple of its 256), row-major: larger sizes
/// tile it with mirrored copies (seamless on the periodic grid, and the same statistics per
/// pixel at every size, where resampling would smooth it).
fn scene(s: usize) -> Vec<f64> {
    let bytes = metafab::render::targets::photo("astronaut").expect("astronaut");
    let img = image::load_from_memory_with_format(bytes, image::ImageFormat::Png)
        .expect("astronaut decodes")
        .to_luma32f();
    let n = img.width() as usize;
    assert!(
        img.height() as usize == n && s % n == 0,
        "{s} is not a multiple of {n}"
    );
    let grey: Vec<f64> = img
        .pixels()
        .map(|p| (p[0] as f64).clamp(0.0, 1.0))
        .collect();
    let mirror = |i: usize| {
        let t = i % (2 * n);
        if t < n {
            t
        } else {
            2 * n - 1 - t
        }
    };
    (0..s * s)
        .map(|i| grey[mirror(i / s) * n + mirror(i % s)])
        .collect()
}

/// A normalised Gaussian of RMS width `sigma` samples, `side` a side.
fn gaussian(side: usize, sigma: f64) -> Vec<f64> {
    let h = (side / 2) as f64;
    let mut k: Vec<f64> = (0..side * side)
        .map(|i| {
            let (x, y) = ((i % side) as f64 - h, (i / side) as f64 - h);
            (-(x * x + y * y) / (2.0 * sigma * sigma)).exp()
        })
        .collect();
    let t: f64 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= t);
    k
}

/// Periodic convolution by the direct sum (independent of the FFTs under test).
fn convolve(x: &[f64], s: usize, k: &[f64], side: usize) -> Vec<f64> {
    let h = side / 2;
    let mut y = vec![0.0; s * s];
    for j in 0..s {
        for ky in 0..side {
            let row = &x[((j + s + h - ky) % s) * s..][..s];
            for kx in 0..side {
                let w = k[ky * side + kx];
                let off = (s + h - kx) % s;
                let out = &mut y[j * s..(j + 1) * s];
                for (i, o) in out.iter_mut().enumerate() {
                    *o += w * row[(i + off) % s];
                }
            }
        }
    }
    y
}

fn median(t: &mut [f64]) -> f64 {
    t.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let n = t.len();
    if n % 2 == 1 {
        t[n / 2]
    } else {
        0.5 * (t[n / 2 - 1] + t[n / 2])
    }
}

/// This process's CPU time (s).
fn cpu_s() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut t) };
    t.tv_sec as f64 + 1e-9 * t.tv_nsec as f64
}

/// The last result, the median wall time, all wall times and the median CPU time of
/// `repeats` calls (the machine is shared: CPU time is the steadier of the two).
fn timed<T>(repeats: usize, mut f: impl FnMut() -> T) -> (T, f64, Vec<f64>, f64) {
    let mut times = Vec::new();
    let mut cpu = Vec::new();
    let mut out = None;
    for _ in 0..repeats {
        let c = cpu_s();
        let t = Instant::now();
        out = Some(f());
        times.push(t.elapsed().as_secs_f64());
        cpu.push(cpu_s() - c);
    }
    let mut sorted = times.clone();
    (
        out.expect("repeats > 0"),
        median(&mut sorted),
        times,
        median(&mut cpu),
    )
}

/// The machine's load averages (1, 5, 15 minutes), as /proc/loadavg states them.
fn load() -> Option<Vec<f64>> {
    let t = std::fs::read_to_string("/proc/loadavg").ok()?;
    Some(
        t.split_whitespace()
            .take(3)
            .filter_map(|v| v.parse().ok())
            .collect(),
    )
}

fn psnr_full(x: &[f64], truth: &[f64], s: usize) -> f64 {
    psnr(
        &Plane::square(x, s, "restored").expect("finite"),
        &Plane::square(truth, s, "truth").expect("finite"),
        1.0,
    )
    .expect("psnr")
}

fn psnr_interior(x: &[f64], truth: &[f64], s: usize) -> f64 {
    let crop = |a: &[f64]| -> Vec<f64> {
        (BORDER..s - BORDER)
            .flat_map(|j| a[j * s + BORDER..j * s + s - BORDER].to_vec())
            .collect()
    };
    let (a, b) = (crop(x), crop(truth));
    let m = s - 2 * BORDER;
    psnr(
        &Plane::square(&a, m, "restored").expect("finite"),
        &Plane::square(&b, m, "truth").expect("finite"),
        1.0,
    )
    .expect("psnr")
}

/// Forward spectrum (transposed layout) of a real image.
fn spectrum(x: &[f64], s: usize) -> Vec<Complex64> {
    let mut a: Vec<Complex64> = x.iter().map(|&v| Complex64::new(v, 0.0)).collect();
    Fft2::new(s).forward(&mut a, &mut Vec::new());
    a
}

/// One size: the case, our restorers, the inputs the peer needs.
struct Case {
    s: usize,
    repeats: usize,
    truth: Vec<f64>,
    capture: Vec<f64>,
    ours: Vec<Value>,
    outputs: Vec<(String, Vec<f64>)>,
    peer_case: Value,
    facts: Value,
}

fn run_ours(s: usize, kernel: &[f64], dir: &Path) -> metafab::Result<Case> {
    let repeats = match s {
        256 => 15,
        512 => 9,
        _ => 5,
    };
    let truth = scene(s);
    let blurred = convolve(&truth, s, kernel, KSIDE);
    let model = NoiseModel::new(FULL_WELL_E, READ_E, BITS, true);
    let dn_white = model.k * PEAK_E;
    let mut rng = rand::rngs::StdRng::seed_from_u64(SEED + s as u64);
    let read = Normal::new(0.0, READ_E).expect("read noise");
    let dn: Vec<f64> = blurred
        .iter()
        .map(|&b| {
            let lam = b * PEAK_E;
            let shot = if lam > 0.0 {
                Poisson::new(lam).expect("lambda").sample(&mut rng)
            } else {
                0.0
            };
            ((shot + read.sample(&mut rng)) * model.k)
                .round()
                .clamp(0.0, model.max_dn)
        })
        .collect();
    let capture: Vec<f64> = dn.iter().map(|d| d / dn_white).collect();
    // The noise model in the capture's units (white = 1).
    let var_px: Vec<f64> = dn
        .iter()
        .map(|&d| model.variance_dn(d) / (dn_white * dn_white))
        .collect();
    let mean_dn = dn.iter().sum::<f64>() / dn.len() as f64;
    let sigma2 = model.variance_dn(mean_dn) / (dn_white * dn_white);

    // The scene's spectrum: the restorers' own fit (`restore::prior::fit`, A / (f^2 + f0^2)
    // with A the median over the band the kernel passes and the signal stands above the noise).
    let w = Wiener::new(kernel, KSIDE, s)?;
    let h = w.spectrum();
    let n2 = (s * s) as f64;
    let law = metafab::restore::prior::fit(&w, &capture, sigma2);
    let amp = law.amplitude;
    let power_law = move |fx: f64, fy: f64| law.at(fx, fy);
    // Crossover on the fx axis: the first frequency where our regulariser reaches |H|^2.
    let kc = (1..=s / 2)
        .find(|&kx| h[kx * s].norm_sqr() <= sigma2 / power_law(frequency(kx, s), 0.0))
        .unwrap_or(s / 2);
    let fc = frequency(kc, s);
    let lap = 2.0 - 2.0 * (std::f64::consts::TAU * fc).cos();
    let balance = sigma2 / power_law(fc, 0.0) / (lap * lap);
    let sweep: Vec<f64> = (-12..=12)
        .map(|k| balance * 10f64.powf(k as f64 / 4.0))
        .collect();
    // The true scene's periodogram (per sample), for the oracle row.
    let xf = spectrum(&truth, s);
    let pgram: Vec<f64> = xf.iter().map(|v| v.norm_sqr() / n2).collect();
    let idx = move |f: f64| ((f * s as f64).round() as isize).rem_euclid(s as isize) as usize;
    let oracle = |fx: f64, fy: f64| pgram[idx(fx) * s + idx(fy)];

    let mut ours = Vec::new();
    let mut outputs = Vec::new();
    let mut rep = None;
    let mut iters = vec![RL_ITERATIONS];
    let mut target = None;
    for precision in [Precision::F64, Precision::F32] {
        let pn = match precision {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
        };
        let (x, t, ts, cpu) = timed(repeats, || {
            Wiener::with_precision(kernel, KSIDE, s, precision)
                .and_then(|w| w.apply(&capture, sigma2, &power_law))
                .expect("wiener")
        });
        ours.push(json!({"method": "wiener", "precision": pn, "ours": "noise model + restore::prior::fit spectrum A / (f^2 + f0^2)", "median_s": t, "times_s": ts, "cpu_median_s": cpu}));
        outputs.push(("wiener".to_string(), x));
        // Self-tuned, as `metafab restore` runs it: the noise variance from the noise model at
        // the capture's mean level and the spectrum fitted to the capture, both timed.
        let (x, t, ts, cpu) = timed(repeats, || {
            let mean = capture.iter().sum::<f64>() / capture.len() as f64;
            let var = model.variance_dn(mean * dn_white) / (dn_white * dn_white);
            let w = Wiener::with_precision(kernel, KSIDE, s, precision).expect("wiener");
            let law = metafab::restore::prior::fit(&w, &capture, var);
            w.apply(&capture, var, &move |fx: f64, fy: f64| law.at(fx, fy))
                .expect("wiener")
        });
        ours.push(json!({"method": "wiener auto", "precision": pn, "ours": "noise model + restore::prior::fit, both timed", "median_s": t, "times_s": ts, "cpu_median_s": cpu}));
        outputs.push(("wiener auto".to_string(), x));
        // Planned once (the kernel's spectrum), applied per frame: a video or a stack of
        // captures through one PSF.
        let planned = Wiener::with_precision(kernel, KSIDE, s, precision)?;
        let (x, t, ts, cpu) = timed(repeats, || {
            planned.apply(&capture, sigma2, &power_law).expect("wiener")
        });
        ours.push(json!({"method": "wiener planned", "precision": pn, "ours": "Wiener planned once; apply per frame timed", "median_s": t, "times_s": ts, "cpu_median_s": cpu}));
        outputs.push(("wiener planned".to_string(), x));
        let (x, t, ts, cpu) = timed(repeats, || {
            Wiener::with_precision(kernel, KSIDE, s, precision)
                .and_then(|w| w.apply(&capture, sigma2, &oracle))
                .expect("wiener")
        });
        ours.push(json!({"method": "wiener oracle", "precision": pn, "ours": "noise model + the true scene's periodogram", "median_s": t, "times_s": ts, "cpu_median_s": cpu}));
        outputs.push(("wiener oracle".to_string(), x));
        let fixed = RlOptions {
            max_iterations: RL_ITERATIONS,
            noise_var: None,
            // Plain Richardson-Lucy, as skimage's.
            offset: 0.0,
            accelerate: false,
            stall: 0.0,
            start: None,
            damping: None,
            tv: None,
        };
        let (x, t, ts, cpu) = timed(repeats, || {
            let c = Convolution::with_precision(kernel, KSIDE, s, precision).expect("kernel");
            richardson_lucy(&capture, &c, &fixed).expect("rl").0
        });
        ours.push(json!({"method": format!("rl {RL_ITERATIONS}"), "precision": pn, "ours": format!("{RL_ITERATIONS} iterations"), "iterations": RL_ITERATIONS, "median_s": t, "times_s": ts, "cpu_median_s": cpu}));
        outputs.push((format!("rl {RL_ITERATIONS}"), x));
        let stopped = RlOptions {
            max_iterations: 500,
            noise_var: Some(var_px.clone()),
            offset: 0.0,
            accelerate: true,
            stall: 0.0,
            start: None,
            damping: None,
            tv: None,
        };
        let ((x, r), t, ts, cpu) = timed(repeats, || {
            let c = Convolution::with_precision(kernel, KSIDE, s, precision).expect("kernel");
            richardson_lucy(&capture, &c, &stopped).expect("rl")
        });
        ours.push(json!({"method": "rl discrepancy", "precision": pn, "ours": format!("discrepancy stop at {} iterations (residual {:.4} of the noise)", r.iterations, r.discrepancy), "iterations": r.iterations, "median_s": t, "times_s": ts, "cpu_median_s": cpu}));
        // The same run against skimage at the iteration count that first reaches its
        // interior PSNR (the time to equal accuracy).
        ours.push(json!({"method": "rl equal psnr", "precision": pn, "ours": format!("the discrepancy stop ({} iterations) against skimage run to the same interior PSNR", r.iterations), "iterations": r.iterations, "median_s": t, "times_s": ts, "cpu_median_s": cpu}));
        target.get_or_insert(psnr_interior(&x, &truth, s));
        outputs.push(("rl discrepancy".to_string(), x.clone()));
        outputs.push(("rl equal psnr".to_string(), x));
        if !iters.contains(&r.iterations) {
            iters.push(r.iterations);
        }
        rep.get_or_insert(r);
    }
    let rep = rep.expect("two precisions ran");

    let file = |n: &str| dir.join(format!("{n}_{s}.npy"));
    write_npy(file("capture"), &[s, s], &capture)?;
    write_npy(file("kernel"), &[KSIDE, KSIDE], kernel)?;
    write_npy(file("truth"), &[s, s], &truth)?;
    let out_dir = dir.join(format!("sk_{s}"));
    std::fs::create_dir_all(&out_dir).map_err(|e| metafab::Error::io(&out_dir, e))?;
    let peer_case = json!({
        "size": s, "repeats": repeats,
        "capture": file("capture"), "kernel": file("kernel"), "truth": file("truth"),
        "out_dir": out_dir, "balance_matched": balance, "balance_sweep": sweep,
        "rl_iterations": iters,
        "border": BORDER, "rl_target_psnr_interior": target, "rl_sweep": RL_SWEEP,
        "rng_seed": SEED,
        "repeats_slow": repeats.min(3),
    });
    let facts = json!({
        "noise_var_white_units": sigma2, "power_law_amplitude": amp,
        "crossover_cycles_per_px": fc, "balance_matched": balance,
        "rl_discrepancy_iterations": rep.iterations,
        "psnr_capture_db": psnr_full(&capture, &truth, s),
    });
    Ok(Case {
        s,
        repeats,
        truth,
        capture,
        ours,
        outputs,
        peer_case,
        facts,
    })
}

/// The peer's JSON, or `None` (said why) when it does not start or fails.
fn run_peer(py: &str, script: &Path, params: &Path) -> Option<Value> {
    match std::process::Command::new(py)
        .env("GLIBC_TUNABLES", metafab::alloc::GLIBC_TUNABLES)
        .arg(script)
        .arg(params)
        .output()
    {
        Ok(o) if o.status.success() => serde_json::from_slice(&o.stdout).ok(),
        Ok(o) => {
            println!(
                "peer {py} failed ({}): {}",
                o.status,
                String::from_utf8_lossy(&o.stderr)
                    .lines()
                    .last()
                    .unwrap_or("")
            );
            None
        }
        Err(e) => {
            println!("peer {py} did not start: {e}");
            None
        }
    }
}

fn python() -> String {
    ["METAFAB_PYTHON", "SKIMAGE_PYTHON"]
        .iter()
        .find_map(|v| std::env::var(v).ok().filter(|p| !p.is_empty()))
        .unwrap_or_else(|| "python3".to_string())
}

fn main() -> metafab::Result<()> {
    let kept = metafab::alloc::keep_freed_memory();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let tmp = tempfile::tempdir().map_err(|e| metafab::Error::io("temp dir", e))?;
    let kernel = gaussian(KSIDE, SIGMA_PX);
    let load_start = load();
    let py = python();
    let script = root.join("examples/peers/skimage_restore.py");
    // Each size: ours, then the peer on the same files, so both run under the same load.
    let mut cases = Vec::new();
    let mut peer_cases: Vec<Option<Value>> = Vec::new();
    let mut peer_meta: Option<Value> = None;
    let mut peer_ok = true;
    for &s in &SIZES {
        let t = Instant::now();
        let case = run_ours(s, &kernel, tmp.path())?;
        eprintln!("ours at {s}: {:.1} s", t.elapsed().as_secs_f64());
        let mut got = None;
        if peer_ok {
            let params_path = tmp.path().join(format!("params_{s}.json"));
            metafab::io::write_json(&params_path, &json!({"cases": [case.peer_case.clone()]}))?;
            let t = Instant::now();
            got = run_peer(&py, &script, &params_path);
            match &got {
                Some(p) => {
                    eprintln!("skimage at {s}: {:.1} s", t.elapsed().as_secs_f64());
                    peer_meta.get_or_insert_with(|| {
                        json!({
                            "python": py, "skimage_version": p["skimage_version"],
                            "numpy_version": p["numpy_version"], "scipy_version": p["scipy_version"],
                            "python_version": p["python"], "calls": p["calls"],
                        })
                    });
                }
                None => {
                    println!("scikit-image not run: our numbers only (peer: null)");
                    peer_ok = false;
                }
            }
        }
        peer_cases.push(got.map(|p| p["cases"][0].clone()));
        cases.push(case);
    }

    let mut rows = Vec::new();
    let mut sizes = Vec::new();
    println!(
        "{:<15} {:>4} {:>5} {:>9} {:>10} {:>7} {:>10} {:>13} {:>10}",
        "method",
        "prec",
        "size",
        "ours s",
        "skimage s",
        "ratio",
        "PSNR ours",
        "PSNR skimage",
        "CPU ratio"
    );
    for (ci, c) in cases.iter().enumerate() {
        let s = c.s;
        let pc = peer_cases[ci].as_ref();
        for (row, (name, x)) in c.ours.iter().zip(&c.outputs) {
            let sk = pc.and_then(|p| match name.as_str() {
                "wiener" => Some(p["wiener_matched"].clone()),
                "wiener oracle" => Some(p["wiener_oracle"].clone()),
                "wiener auto" => Some(p["unsupervised_wiener"].clone()),
                "wiener planned" => Some(p["wiener_matched"].clone()),
                "rl equal psnr" => Some(p["rl_equal"].clone()),
                _ => p["rl"].as_array().and_then(|a| {
                    a.iter()
                        .find(|r| r["iterations"] == row["iterations"])
                        .cloned()
                }),
            });
            let sk_x = sk.as_ref().and_then(|v| {
                v["output"]
                    .as_str()
                    .and_then(|p| read_npy(p, 1 << 30).ok())
                    .map(|(_, d)| d)
            });
            let ours_s = row["median_s"].as_f64().expect("time");
            let sk_s = sk.as_ref().and_then(|v| v["median_s"].as_f64());
            let ratio = sk_s.map(|t| t / ours_s);
            let ours_cpu = row["cpu_median_s"].as_f64().expect("cpu time");
            let sk_cpu = sk.as_ref().and_then(|v| v["cpu_median_s"].as_f64());
            let cpu_ratio = sk_cpu.map(|t| t / ours_cpu);
            let p_ours = psnr_full(x, &c.truth, s);
            let p_sk = sk_x.as_ref().map(|y| psnr_full(y, &c.truth, s));
            println!(
                "{:<15} {:>4} {:>5} {:>9.4} {:>10} {:>7} {:>10.2} {:>13} {:>10}",
                name,
                row["precision"].as_str().unwrap_or(""),
                s,
                ours_s,
                sk_s.map_or("n/a".into(), |t| format!("{t:.4}")),
                ratio.map_or("n/a".into(), |r| format!("{r:.2}x")),
                p_ours,
                p_sk.map_or("n/a".into(), |p| format!("{p:.2}")),
                cpu_ratio.map_or("n/a".into(), |r| format!("{r:.2}x")),
            );
            rows.push(json!({
                "method": name, "precision": row["precision"], "size": s, "repeats": c.repeats,
                "ours": row["ours"], "ours_median_s": ours_s, "ours_times_s": row["times_s"],
                "skimage": sk.as_ref().map(|v| {
                    let mut v = v.clone();
                    if let Some(o) = v.as_object_mut() {
                        o.remove("output");
                    }
                    v
                }),
                "skimage_median_s": sk_s,
                "ratio_skimage_over_ours": ratio,
                "ours_cpu_median_s": ours_cpu, "skimage_cpu_median_s": sk_cpu,
                "cpu_ratio_skimage_over_ours": cpu_ratio,
                "psnr_ours_db": p_ours, "psnr_skimage_db": p_sk,
                "psnr_interior_ours_db": psnr_interior(x, &c.truth, s),
                "psnr_interior_skimage_db": sk_x.as_ref().map(|y| psnr_interior(y, &c.truth, s)),
            }));
        }
        let mut f = c.facts.clone();
        f["size"] = json!(s);
        f["psnr_capture_interior_db"] = json!(psnr_interior(&c.capture, &c.truth, s));
        sizes.push(f);
    }
    for f in &sizes {
        println!(
            "capture {}: PSNR {:.2} dB; RL discrepancy stop after {} iterations; matched balance {:.3e}",
            f["size"],
            f["psnr_capture_db"].as_f64().unwrap_or(f64::NAN),
            f["rl_discrepancy_iterations"],
            f["balance_matched"].as_f64().unwrap_or(f64::NAN)
        );
    }
    metafab::io::write_json(
        root.join("reports/bench/restore_skimage.json"),
        &json!({
            "definition": "shift-invariant deconvolution, ours (src/restore) against scikit-image on the same capture in the same run: the time from capture and kernel to the estimate (median of the repeats, wall clock and process CPU; ours Wiener::new + apply and Convolution::new + richardson_lucy; skimage wiener(..., clip=False), unsupervised_wiener(..., clip=False) and richardson_lucy(..., clip=False)), the ratio skimage / ours, and PSNR (peak 1) against the true scene by metafab::restore::metrics::psnr, over the whole image and leaving out a border",
            "case": {
                "scene": "photo astronaut (256 x 256), grey (image crate luma of the sRGB PNG) in [0, 1]; 512 and 1024 tile it with mirrored copies (2 x 2, 4 x 4)",
                "kernel": format!("Gaussian sigma {SIGMA_PX} px, {KSIDE} x {KSIDE}, unit sum"),
                "blur": "periodic convolution (direct sum)",
                "exposure": format!("{PEAK_E} e- at white, full well {FULL_WELL_E} e-, read noise {READ_E} e-, {BITS} bits; Poisson + Gaussian, rounded to DN, scaled so white is 1"),
                "seed": format!("StdRng::seed_from_u64({SEED} + size)"),
                "interior_border_px": BORDER,
            },
            "rows_note": "wiener: ours with the noise model's variance at the mean level and the restorers' own spectrum fit (restore::prior::fit: A / (f^2 + f0^2), A the median over the band the kernel passes at half and the signal stands twice above the noise); skimage at the balance equal to our regulariser at our crossover frequency on the fx axis (Laplacian |L| = 2 - 2 cos 2 pi f there). wiener oracle: ours with the true scene's periodogram; skimage at the best balance of a 25-point sweep by squared error against the truth. rl: same iteration count both sides; skimage starts at 0.5 and convolves with zero padding (mode='same') where ours is periodic like the blur. rl discrepancy: ours stopped by the discrepancy principle on the noise model's per-pixel variance; skimage run for the same count. wiener auto: both self-tuned (ours: noise model + prior fit, timed; skimage: unsupervised_wiener, seeded). wiener planned: ours planned once, apply timed; skimage's wiener call as in the wiener row. rl equal psnr: our discrepancy-stopped run against skimage at the first count of its sweep (skimage.rl_equal.sweep_iterations_psnr_interior_db) reaching our interior PSNR",
            "heap": if kept { format!("both sides keep freed memory (glibc malloc: ours by mallopt, metafab::alloc::keep_freed_memory, as the metafab binary does; the peer by GLIBC_TUNABLES={})", metafab::alloc::GLIBC_TUNABLES) } else { "the C library's default (mallopt refused)".to_string() },
            "threads": "single-threaded on both sides (rustfft; numpy/scipy.fft without workers)",
            "machine": "2 cores (shared with other sessions), release build",
            "load_average_1_5_15_min": {"start": load_start, "end": load()},
            "peer": peer_meta,
            "sizes": sizes,
            "rows": rows,
        }),
    )?;
    Ok(())
}
