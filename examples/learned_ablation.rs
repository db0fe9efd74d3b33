//! The seed's ablation on the digital twin's held-out pairs: the flat-fielded capture, every
//! classical restorer (on the *nominal* bank, which is all a user of the masks knows), and
//! each learned network given on the command line, measured against the pairs' truths with
//! the project's own figures (PSNR, SSIM, the bar target's contrast at the centre and the
//! edge). Writes `reports/learned/ablation.json` and `ablation.md`.
//!
//! ```text
//! cargo run --release --features learned --example learned_ablation -- \
//!     [--out out/fisheye140] [--nets-only] name=DIR[:plain] ...
//! ```
//!
//! Each `name=DIR` is a training folder (`weights.bpk`, `state.json`); the width and whether
//! the network has attention are read from `state.json` (`:plain` forces the plain U-Net).
//! `--nets-only` skips the classical restorers and writes nothing (a look at a run in
//! progress).

use metafab::learned::net::NetConfig;
use metafab::learned::precondition::{lit, Precondition};
use metafab::learned::{infer, pairs, train};
use metafab::render::bank::Bank;
use metafab::render::colour::Spectra;
use metafab::render::field::HeightCurve;
use metafab::render::model::{self, ModelOptions};
use metafab::restore::methods::{prepare, restore_prepared, Method, RestoreOptions};
use metafab::restore::predict::noise_of;
use metafab::restore::quality::{Layout, Quality};
use metafab::twin::{self, TwinOptions};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Serialize)]
struct Row {
    method: String,
    /// Means over the held-out pairs.
    psnr_db: f64,
    ssim: f64,
    /// Bar target, mean over R, G, B.
    contrast_centre: Option<f64>,
    contrast_edge: Option<f64>,
    seconds_per_pair: f64,
    /// Networks: one 540 x 540 RGB inference (the seed's capture size), seconds, best of 3.
    seconds_540: Option<f64>,
    per_pair: Vec<Quality>,
}

fn mean3(v: Option<[f64; 3]>) -> Option<f64> {
    v.map(|a| (a[0] + a[1] + a[2]) / 3.0)
}

fn summarise(method: &str, qs: Vec<Quality>, seconds: f64) -> Row {
    let k = qs.len().max(1) as f64;
    let bars = qs.iter().find(|q| q.contrast_centre.is_some());
    Row {
        method: method.to_string(),
        psnr_db: qs.iter().map(|q| q.psnr_db).sum::<f64>() / k,
        ssim: qs.iter().map(|q| q.ssim).sum::<f64>() / k,
        contrast_centre: bars.and_then(|q| mean3(q.contrast_centre)),
        contrast_edge: bars.and_then(|q| mean3(q.contrast_edge)),
        seconds_per_pair: seconds / k,
        seconds_540: None,
        per_pair: qs,
    }
}

fn f64s(p: &[Vec<f32>; 3]) -> [Vec<f64>; 3] {
    [0, 1, 2].map(|c| p[c].iter().map(|&v| v as f64).collect())
}

fn main() -> metafab::Result<()> {
    metafab::alloc::keep_freed_memory();
    let mut out = PathBuf::from("out/fisheye140");
    let mut nets: Vec<(String, PathBuf, bool)> = Vec::new();
    // Only the networks, printed and not written (a look at a run in progress).
    let mut nets_only = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        if a == "--nets-only" {
            nets_only = true;
        } else if a == "--out" {
            out = PathBuf::from(args.next().expect("--out DIR"));
        } else if let Some((name, rest)) = a.split_once('=') {
            let (dir, plain) = match rest.strip_suffix(":plain") {
                Some(d) => (d, true),
                None => (rest, false),
            };
            nets.push((name.to_string(), PathBuf::from(dir), plain));
        } else {
            eprintln!("usage: learned_ablation [--out DIR] [--nets-only] name=DIR[:plain] ...");
            std::process::exit(2);
        }
    }
    let recipe = metafab::recipe::load("layouts/fisheye140.toml")?;
    let sys = &recipe.recipe.system;
    let bank = Bank::load(&out.join("backsim"))?;
    let held = pairs::load(&twin::folder(&out).join("held_out"))?;
    let n = held.n;
    let half_fov = sys
        .optics
        .half_fov_deg
        .min(bank.fields_deg.last().copied().unwrap_or(0.0));
    let (_, scenes) = twin::pairs::scenes(&TwinOptions::default(), half_fov)?;
    assert_eq!(
        scenes.len(),
        held.pairs.len(),
        "held-out scenes as the twin wrote them"
    );
    let pixel_um = sys.sensor.pixel_pitch_um;
    let theta = scenes[0].theta_max();
    // The nominal model at one DN per unit power, then at the exposure the white field shows
    // (the median over the lit centre of white DN / flat per DN-per-power): the calibration a
    // user makes from their white capture.
    let unit = model::build(&bank, n, pixel_um, theta, 1.0, &ModelOptions::default())?;
    let mut ratios: Vec<f64> = (0..n * n)
        .filter(|&i| {
            let (x, y) = (
                (i % n) as f64 - 0.5 * n as f64,
                (i / n) as f64 - 0.5 * n as f64,
            );
            x.hypot(y) < 0.25 * n as f64 && unit.flat[1][i] > 0.0
        })
        .map(|i| held.white[1][i] as f64 / unit.flat[1][i])
        .collect();
    ratios.sort_by(f64::total_cmp);
    let dpp = ratios[ratios.len() / 2];
    let m = model::build(&bank, n, pixel_um, theta, dpp, &ModelOptions::default())?;
    let row = &bank.psfs[bank.wavelength(m.reference_nm).expect("bank wavelength")];
    let curve = HeightCurve::new(row).expect("the bank's height curve");
    let layouts: Vec<Layout> = scenes.iter().map(|s| Layout::new(s, &curve, &m)).collect();
    let sensor = metafab::render::sensor::SensorOptions {
        bits: held.bits,
        ..Default::default()
    };
    let noise = noise_of(&sensor);
    let mut rows = Vec::new();
    // The capture, flat-fielded by the white.
    let qs: Vec<Quality> = held
        .pairs
        .iter()
        .zip(&layouts)
        .map(|(p, l)| l.measure(&f64s(&p.input), &f64s(&p.truth), n))
        .collect::<metafab::Result<_>>()?;
    rows.push(summarise("capture (flat-fielded)", qs, 0.0));
    // Classical, on the nominal bank.
    let mut per_method: Vec<(Vec<Quality>, f64)> = vec![(Vec::new(), 0.0); Method::ALL.len()];
    for (p, l) in held.pairs.iter().zip(&layouts).filter(|_| !nets_only) {
        let y = f64s(&p.dn);
        let prep = prepare(&bank, &m, &Spectra::default(), &noise, &y, true)?;
        let mut multi: Option<[Vec<f64>; 3]> = None;
        for (k, &method) in Method::ALL.iter().enumerate() {
            let r = restore_prepared(
                &m,
                &noise,
                &y,
                &prep,
                &RestoreOptions {
                    method,
                    ..RestoreOptions::default()
                },
                multi.as_ref(),
            )?;
            if method == Method::MultiWiener {
                multi = Some(r.ideal.clone());
            }
            per_method[k]
                .0
                .push(l.measure(&r.ideal, &f64s(&p.truth), n)?);
            per_method[k].1 += r.seconds;
        }
    }
    for (k, (qs, s)) in per_method.into_iter().enumerate().filter(|_| !nets_only) {
        rows.push(summarise(Method::ALL[k].name(), qs, s));
    }
    // The networks.
    let d = train::device();
    // The image circle the preconditioner zeroes outside, from the white field.
    let inside = lit(&held.white);
    for (name, dir, plain) in &nets {
        let state: serde_json::Value =
            serde_json::from_str(&metafab::io::read_text(dir.join("state.json"))?)
                .expect("state.json");
        let width = state
            .pointer("/options/net/width")
            .and_then(|v| v.as_u64())
            .unwrap_or(12) as usize;
        let attention = state
            .pointer("/options/net/attention")
            .and_then(|v| v.as_bool())
            .unwrap_or(true);
        let cfg = NetConfig {
            width,
            attention: attention && !plain,
        };
        let net = train::load_net(&dir.join("weights.bpk"), &cfg, &d)?;
        // A run trained through the Wiener preconditioner takes its input through the same
        // filter, kept beside its weights (the preconditioning is timed with the network).
        let pre = state
            .pointer("/options/precondition")
            .and_then(|v| v.as_bool())
            .unwrap_or(false)
            .then(|| Precondition::load(dir))
            .transpose()?;
        let run =
            |input: &[Vec<f32>; 3], s: usize, inside: &[bool]| -> metafab::Result<[Vec<f32>; 3]> {
                let x = match &pre {
                    Some(p) => p.apply(input, s, s, inside)?,
                    None => input.clone(),
                };
                Ok(infer::restore_image(&net, &x, s, &d))
            };
        let t0 = Instant::now();
        let mut qs = Vec::new();
        for (p, l) in held.pairs.iter().zip(&layouts) {
            let r = run(&p.input, n, &inside)?;
            qs.push(l.measure(&f64s(&r), &f64s(&p.truth), n)?);
        }
        let mut row = summarise(name, qs, t0.elapsed().as_secs_f64());
        // The centre 540 x 540 of the first pair (or all of it when smaller).
        let s = n.min(540);
        let o = (n - s) / 2;
        let crop: [Vec<f32>; 3] = [0, 1, 2].map(|c| {
            (0..s * s)
                .map(|i| held.pairs[0].input[c][(o + i / s) * n + o + i % s])
                .collect()
        });
        let crop_inside: Vec<bool> = (0..s * s)
            .map(|i| inside[(o + i / s) * n + o + i % s])
            .collect();
        let best = (0..3)
            .map(|_| {
                let t = Instant::now();
                let _ = run(&crop, s, &crop_inside);
                t.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min);
        row.seconds_540 = Some(best);
        rows.push(row);
    }
    let best_classical = rows[1..=if nets_only { 0 } else { Method::ALL.len() }]
        .iter()
        .max_by(|a, b| a.psnr_db.total_cmp(&b.psnr_db))
        .map(|r| r.method.clone())
        .unwrap_or_default();
    let mut md = String::from(
        "# Ablation on the digital twin's held-out pairs (SIMULATED)\n\n\
         The held-out pairs of `metafab twin` (the bar target, the Siemens star, dead leaves of \
         unseen seeds), rendered through the twin's bank with its sensor and noise. Classical \
         restorers use the nominal bank (what the masks' user knows); networks take the capture \
         flat-fielded by the twin's white field (through the run's Wiener preconditioner, built from the nominal bank, where it was trained with one). Means over the pairs; contrast on the bar \
         target, mean over R, G, B.\n\n\
         | method | PSNR dB | SSIM | contrast centre | contrast edge | s per pair | s per 540^2 |\n|---|---|---|---|---|---|---|\n",
    );
    let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
    for r in &rows {
        md.push_str(&format!(
            "| {}{} | {:.2} | {:.4} | {} | {} | {:.2} | {} |\n",
            r.method,
            if r.method == best_classical {
                " (best classical)"
            } else {
                ""
            },
            r.psnr_db,
            r.ssim,
            f(r.contrast_centre),
            f(r.contrast_edge),
            r.seconds_per_pair,
            r.seconds_540.map_or("-".to_string(), |x| format!("{x:.2}"))
        ));
    }
    print!("{md}");
    if nets_only {
        return Ok(());
    }
    let dir = Path::new("reports/learned");
    std::fs::create_dir_all(dir).expect("reports/learned");
    metafab::io::write_json(
        dir.join("ablation.json"),
        &serde_json::json!({
            "simulated": true,
            "held_out": held.dir,
            "held_out_source": held.source,
            "pairs": held.pairs.len(),
            "pixels": n,
            "dn_per_power_from_white": dpp,
            "best_classical": best_classical,
            "rows": rows,
        }),
    )?;
    metafab::io::write_atomic(dir.join("ablation.md"), md.as_bytes())?;
    Ok(())
}
