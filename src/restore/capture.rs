//! A capture to restore, read and checked against what made it: `capture.png` (the sensor's
//! digital numbers) or `capture.npy` (linear irradiance), with the `render.json` beside it
//! (pixels, pitch, the scene's largest field, the sensor, and the sha256 of the bank's
//! `mtf.json`). Refused with a one-line error: a missing or unreadable `render.json`, an image
//! of the wrong size or bit depth, an `.npy` of the wrong shape or with a non-finite pixel, and
//! a capture whose bank is not this recipe's (another recipe, or masks simulated since).

use crate::error::{Error, Result};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The fields of `render.json` a restoration reads.
#[derive(Debug, Clone, Deserialize)]
pub struct RenderRecord {
    pub scene: String,
    pub pixels: usize,
    pub pixel_um: f64,
    pub scene_max_field_deg: f64,
    pub electrons_per_unit_power: f64,
    pub bank: String,
    pub bank_mtf_sha256: String,
    pub sensor: SensorRecord,
}

/// The sensor as `render.json` records it.
#[derive(Debug, Clone, Deserialize)]
pub struct SensorRecord {
    pub full_well_e: f64,
    pub read_noise_e: f64,
    pub bits: u32,
    pub noise: bool,
}

/// A checked capture: DN per channel on the render's grid.
#[derive(Debug, Clone)]
pub struct LoadedCapture {
    pub path: PathBuf,
    pub record: RenderRecord,
    pub dn: [Vec<f64>; 3],
    pub dn_per_power: f64,
    pub sha256: String,
}

/// Read `path` and the `render.json` beside it.
pub fn load(path: &Path) -> Result<LoadedCapture> {
    let json = path.with_file_name("render.json");
    let text = crate::io::read_text(&json).map_err(|_| {
        Error::input(
            &json,
            "render.json",
            format!(
                "not found or unreadable beside the capture {} (allowed: a capture in the folder metafab render wrote, with its render.json)",
                path.display()
            ),
        )
    })?;
    let record: RenderRecord = serde_json::from_str(&text).map_err(|e| {
        Error::input(
            &json,
            format!("line {}", e.line()),
            format!(
                "{e} (allowed: a render.json written by metafab render, version 0.14 or later)"
            ),
        )
    })?;
    let n = record.pixels;
    let ok = |v: f64| v.is_finite() && v > 0.0;
    let sen = &record.sensor;
    // Each key on its own, so the error names the one that is wrong and shows its value.
    let checks: [(&str, String, bool, &str); 7] = [
        ("pixels", n.to_string(), n > 0 && n <= 16384, "1 to 16384"),
        (
            "pixel_um",
            record.pixel_um.to_string(),
            ok(record.pixel_um),
            "a positive finite pitch",
        ),
        (
            "electrons_per_unit_power",
            record.electrons_per_unit_power.to_string(),
            ok(record.electrons_per_unit_power),
            "a positive finite gain (0: the render lit no pixel)",
        ),
        (
            "sensor.full_well_e",
            sen.full_well_e.to_string(),
            ok(sen.full_well_e),
            "positive and finite",
        ),
        (
            "sensor.read_noise_e",
            sen.read_noise_e.to_string(),
            sen.read_noise_e.is_finite() && sen.read_noise_e >= 0.0,
            "finite and >= 0",
        ),
        (
            "sensor.bits",
            sen.bits.to_string(),
            sen.bits == 8 || sen.bits == 16,
            "8 or 16",
        ),
        (
            "scene_max_field_deg",
            record.scene_max_field_deg.to_string(),
            record.scene_max_field_deg.is_finite(),
            "finite",
        ),
    ];
    if let Some((key, v, _, allowed)) = checks.iter().find(|c| !c.2) {
        return Err(Error::input(
            &json,
            *key,
            format!("{v} (allowed: {allowed})"),
        ));
    }
    let max_dn = ((1u64 << record.sensor.bits) - 1) as f64;
    let dn_per_power = record.electrons_per_unit_power * max_dn / record.sensor.full_well_e;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let dn: [Vec<f64>; 3] = match ext.as_str() {
        "png" => {
            let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
                .map_err(|e| Error::input(path, "png", format!("{e} (allowed: the capture.png metafab render wrote)")))?;
            if img.width() as usize != n || img.height() as usize != n {
                return Err(Error::input(
                    path,
                    "size",
                    format!(
                        "{} x {} pixels, but render.json says {n} x {n} (allowed: the capture as rendered)",
                        img.width(),
                        img.height()
                    ),
                ));
            }
            let bits = match img.color() {
                image::ColorType::Rgb8 => 8,
                image::ColorType::Rgb16 => 16,
                c => {
                    return Err(Error::input(
                        path,
                        "colour type",
                        format!("{c:?} (allowed: RGB, 8 or 16 bits, as metafab render writes)"),
                    ))
                }
            };
            if bits != record.sensor.bits {
                return Err(Error::input(
                    path,
                    "bit depth",
                    format!(
                        "{bits} bits, but render.json's sensor has {} (allowed: the capture's own bit depth)",
                        record.sensor.bits
                    ),
                ));
            }
            let rgb = img.to_rgb16();
            let scale = if bits == 8 { 1.0 / 257.0 } else { 1.0 };
            let mut out: [Vec<f64>; 3] = Default::default();
            for (c, o) in out.iter_mut().enumerate() {
                *o = rgb.pixels().map(|p| p.0[c] as f64 * scale).collect();
            }
            out
        }
        "npy" => {
            let (shape, data) = crate::npy::read_npy(path, (n as u64 * n as u64 * 3 * 8) + 4096)?;
            if shape != [n, n, 3] {
                return Err(Error::input(
                    path,
                    "shape",
                    format!("{shape:?}, but render.json says [{n}, {n}, 3] (allowed: the capture.npy as rendered)"),
                ));
            }
            if let Some(i) = data.iter().position(|v| !v.is_finite()) {
                return Err(Error::input(
                    path,
                    format!("pixel (row {}, column {}, channel {})", i / 3 / n, (i / 3) % n, i % 3),
                    format!("{} (allowed: finite irradiances)", data[i]),
                ));
            }
            let area = record.pixel_um * record.pixel_um;
            let mut out: [Vec<f64>; 3] = Default::default();
            for (c, o) in out.iter_mut().enumerate() {
                *o = (0..n * n).map(|i| data[i * 3 + c] * area * dn_per_power).collect();
            }
            out
        }
        _ => {
            return Err(Error::input(
                path,
                "extension",
                format!("{ext:?} (allowed: .png, the digital numbers, or .npy, the linear irradiance, as metafab render writes them)"),
            ))
        }
    };
    Ok(LoadedCapture {
        path: path.to_path_buf(),
        record,
        dn,
        dn_per_power,
        sha256: crate::io::sha256_hex(&bytes),
    })
}

/// Check that the capture's bank is the one at `bank_dir` (same `mtf.json` bytes).
pub fn check_bank(c: &LoadedCapture, bank_dir: &Path) -> Result<()> {
    let mtf = bank_dir.join("mtf.json");
    let have = crate::io::sha256_file(&mtf).unwrap_or_default();
    if have != c.record.bank_mtf_sha256 {
        return Err(Error::input(
            c.path.with_file_name("render.json"),
            "bank_mtf_sha256",
            format!(
                "{} is not the sha256 of {} ({}): the capture was rendered from another recipe's masks or an older back-simulation (allowed: a capture rendered from this recipe's current bank; render it again)",
                c.record.bank_mtf_sha256,
                mtf.display(),
                if have.is_empty() { "missing" } else { &have }
            ),
        ));
    }
    Ok(())
}
