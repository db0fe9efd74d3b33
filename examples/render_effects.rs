//! The seed's effects in the render of the reference lens (before restoration): the bar
//! target's contrast at the centre and at the edge of the field, with and without the stray
//! light; the colour fringes (each wavelength's chief-ray height against 532 nm's, from the
//! bank); the central bright speckle (the stray light's share of the capture near the axis).
//! With `--near-bank` (a bank back-simulated for a point at 20 mm, `metafab backsim
//! --object-distance-mm 20`), the same bars as a flat target 20 mm away, as the seed's scenes
//! were, through that bank. Rendered by the default method (low-rank). Writes
//! `reports/render/effects.json` and the captures `reports/render/bars{,_no_stray,_20mm}.png`.
//!
//! `cargo run --release --example render_effects -- [--bank out/fisheye140/backsim]
//! [--near-bank out/fisheye140/backsim_d20mm] [--period-deg 0.9]`

use metafab::progress::Progress;
use metafab::render::bank::Bank;
use metafab::render::scene::{Extent, Scene};
use metafab::render::{self, RenderOptions};

fn arg(name: &str, default: &str) -> String {
    let a: Vec<String> = std::env::args().collect();
    a.iter()
        .position(|x| x == name)
        .and_then(|i| a.get(i + 1).cloned())
        .unwrap_or_else(|| default.to_string())
}

/// Contrast (max - min) / (max + min) of the column profile (mean over rows) of channel `ch`
/// in the window of half-size `h` pixels centred on pixel (`cx`, `cy`).
fn contrast(c: &render::Capture, ch: usize, cx: usize, cy: usize, h: usize) -> f64 {
    let m = c.pixels;
    let prof: Vec<f64> = (cx - h..=cx + h)
        .map(|x| {
            (cy - h..=cy + h)
                .map(|y| c.linear[ch][y * m + x])
                .sum::<f64>()
        })
        .collect();
    let (lo, hi) = prof
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
    (hi - lo) / (hi + lo)
}

fn main() -> metafab::Result<()> {
    let bank = Bank::load(std::path::Path::new(&arg(
        "--bank",
        "out/fisheye140/backsim",
    )))?;
    let period: f64 = arg("--period-deg", "0.9").parse().expect("--period-deg");
    let near_dir = arg("--near-bank", "out/fisheye140/backsim_d20mm");
    // The bar target spans the field to its corners (70 deg): 16 scene pixels per period.
    let full = 98.99;
    let side = (full / period * 16.0).round() as usize;
    let scene = Scene::builtin(
        "bars",
        side,
        Extent::Angular {
            full_width_deg: full,
        },
    )?;
    let base = RenderOptions {
        estimate_samples: 400,
        sensor: render::sensor::SensorOptions {
            noise: false,
            ..Default::default()
        },
        ..RenderOptions::default()
    };
    let with = render::render(&bank, &scene, &base, &Progress::hidden())?;
    let without = render::render(
        &bank,
        &scene,
        &RenderOptions {
            stray: false,
            ..base.clone()
        },
        &Progress::hidden(),
    )?;
    // The same bars as a flat target 20 mm away, through the bank for that distance, its
    // width chosen so the bars' angular period at the centre is the angular target's
    // (width / distance = the angular width in rad; a flat target's period shrinks off axis
    // as cos^2 theta, so only the centre is compared).
    let near = if std::path::Path::new(&near_dir).join("mtf.json").is_file() {
        let nb = Bank::load(std::path::Path::new(&near_dir))?;
        let d_mm = nb.object_distance_mm.unwrap_or(f64::INFINITY);
        let width = d_mm * full.to_radians();
        let planar = Scene::builtin(
            "bars",
            side,
            Extent::Planar {
                width_mm: width,
                distance_mm: d_mm,
            },
        )?;
        Some((
            d_mm,
            render::render(&nb, &planar, &base, &Progress::hidden())?,
        ))
    } else {
        None
    };
    let m = with.pixels;
    let c0 = m / 2;
    let wi = bank.wavelength(532.0).expect("532 nm");
    let row = &bank.psfs[wi];
    let curve = metafab::render::field::HeightCurve::new(row).expect("heights rise");
    // Edge window: at 60 deg on the diagonal (the square scene reaches 70 deg only at its
    // corners; along the axes it ends at half its width, 49.5 deg).
    let r60 = curve.eval(60f64.to_radians()).0;
    let d = (r60 / std::f64::consts::SQRT_2 / with.report.pixel_um).round() as usize;
    let (ex, ey) = (c0 + d, c0 + d);
    let h = 12;
    let names = ["R", "G", "B"];
    let mut rows = Vec::new();
    for (ch, name) in names.iter().enumerate() {
        let v = serde_json::json!({
            "channel": name,
            "centre_with_stray": contrast(&with, ch, c0, c0, h),
            "centre_without_stray": contrast(&without, ch, c0, c0, h),
            "edge_60deg_with_stray": contrast(&with, ch, ex, ey, h),
            "edge_60deg_without_stray": contrast(&without, ch, ex, ey, h),
            "centre_20mm": near.as_ref().map(|(_, c)| contrast(c, ch, c.pixels / 2, c.pixels / 2, h)),
        });
        println!("{v}");
        rows.push(v);
    }
    // The central speckle: stray light's share of the capture within 50 um of the axis.
    let r_px = (50.0 / with.report.pixel_um) as isize;
    let (mut s_with, mut s_without) = (0.0, 0.0);
    for y in -r_px..=r_px {
        for x in -r_px..=r_px {
            if x * x + y * y > r_px * r_px {
                continue;
            }
            let k = (c0 as isize + y) as usize * m + (c0 as isize + x) as usize;
            s_with += with.linear[1][k];
            s_without += without.linear[1][k];
        }
    }
    let speckle = 1.0 - s_without / s_with;
    println!("stray share within 50 um of the axis (G): {speckle:.3}");
    // Colour fringes: chief-ray heights per wavelength against 532 nm's.
    let fringes: Vec<serde_json::Value> = bank
        .wavelengths_nm
        .iter()
        .zip(&bank.psfs)
        .map(|(w, r)| {
            serde_json::json!({
                "wavelength_nm": w,
                "dr_um": r.iter().zip(row).map(|(p, q)| [p.field_deg, p.chief_um - q.chief_um]).collect::<Vec<_>>(),
            })
        })
        .collect();
    for f in &fringes {
        println!("{f}");
    }
    std::fs::create_dir_all("reports/render").ok();
    let bits = 8;
    let mut outs = vec![(&with, "bars"), (&without, "bars_no_stray")];
    if let Some((_, c)) = &near {
        outs.push((c, "bars_20mm"));
    }
    for (c, stem) in outs {
        let dir =
            std::env::temp_dir().join(format!("metafab_effects_{stem}_{}", std::process::id()));
        let files = render::write(c, bits, &dir)?;
        std::fs::copy(&files[0], format!("reports/render/{stem}.png")).expect("copy");
        std::fs::remove_dir_all(&dir).ok();
    }
    metafab::io::write_json(
        "reports/render/effects.json",
        &serde_json::json!({
            "definition": "bar target (vertical bars, period `period_deg` of field) rendered with the default method (low-rank), no noise, error against exact superposition estimated at 400 sampled pixels (`estimated_error`): contrast (max - min) / (max + min) of the column profile in a 25 x 25 pixel window at the centre and at 60 deg on the diagonal, with and without the stray light, and at the centre for the same bars as a flat target 20 mm away (same angular period at the centre) through the bank for that distance (`centre_20mm`, where a near bank was given); speckle = the stray light's share of the G channel within 50 um of the axis; fringes = chief-ray height at each wavelength minus 532 nm's, per simulated field (um, radial)",
            "period_deg": period, "scene_pixels": side,
            "method": with.report.method, "method_settings": with.report.method_settings,
            "estimated_error": with.report.estimated_error,
            "estimated_error_se": with.report.estimated_error_se,
            "near_distance_mm": near.as_ref().map(|(d, _)| *d),
            "near_estimated_error": near.as_ref().and_then(|(_, c)| c.report.estimated_error),
            "contrast": rows, "speckle_share_50um": speckle, "fringes": fringes,
            "seed_hardware_contrast": {"centre": 0.062, "edge": 0.313, "source": "seed paper (BRIEF.md): bar target on hardware, before restoration"},
        }),
    )?;
    Ok(())
}
