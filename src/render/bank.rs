//! The PSF bank: the back-simulation's PSFs of the masks as written (`backsim/mtf.json` and
//! its `psf/*.npy`, or a variant folder such as `backsim_d20mm/` for an object at 20 mm), each where it lands on the pixel plane, with its power budget and the
//! map of the light beyond its window's reach. Read through the files, not backsim's types:
//! the file is the boundary between the stages.

use crate::error::{Error, Result};
use crate::npy::read_npy;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Largest PSF or stray-map file read (bytes): a 2001 x 2001 f64 window.
pub const MAX_NPY_BYTES: u64 = 8 * 2001 * 2001 + 4096;

/// One PSF of the bank: field angle `field_deg` (in air, tilt in the x-z plane), so the image
/// lies on +x; samples row-major `[y][x]`, sample `(m / 2, m / 2)` at `(centre_um, 0)`.
#[derive(Debug, Clone)]
pub struct BankPsf {
    pub field_deg: f64,
    pub wavelength_nm: f64,
    pub m: usize,
    pub pitch_um: f64,
    pub centre_um: f64,
    /// The chief ray's image point (um, on +x): the registration point.
    pub chief_um: f64,
    /// |u|^2 of a unit-amplitude incident wave (unit irradiance on the aperture plane).
    pub intensity: Vec<f64>,
    /// Power through the front aperture for that wave (um^2).
    pub aperture_power: f64,
    /// Undiffracted fraction of the transmitted light (of the aperture power).
    pub zero_order: f64,
    /// The light beyond the PSF window's reach.
    pub stray: Landing,
}

impl BankPsf {
    /// Sum of the samples x pitch^2.
    pub fn power(&self) -> f64 {
        self.intensity.iter().sum::<f64>() * self.pitch_um * self.pitch_um
    }

    /// Power of the window's samples farther than `r_um` from the chief-ray point.
    pub fn power_outside(&self, r_um: f64) -> f64 {
        let k = (self.m / 2) as f64;
        let dx = self.centre_um - self.chief_um;
        let mut out = 0.0;
        for (i, v) in self.intensity.iter().enumerate() {
            let x = ((i % self.m) as f64 - k) * self.pitch_um + dx;
            let y = ((i / self.m) as f64 - k) * self.pitch_um;
            if x * x + y * y > r_um * r_um {
                out += v;
            }
        }
        out * self.pitch_um * self.pitch_um
    }

    /// The smallest radius about the chief-ray point outside which at most `frac` of the
    /// window's power lies (um).
    pub fn radius_containing(&self, frac: f64) -> f64 {
        let k = (self.m / 2) as f64;
        let dx = self.centre_um - self.chief_um;
        let mut s: Vec<(f64, f64)> = self
            .intensity
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                let x = ((i % self.m) as f64 - k) * self.pitch_um + dx;
                let y = ((i / self.m) as f64 - k) * self.pitch_um;
                (x.hypot(y), v)
            })
            .collect();
        s.sort_by(|a, b| b.0.total_cmp(&a.0));
        let total: f64 = self.intensity.iter().sum();
        let mut outside = 0.0;
        for &(r, v) in &s {
            if outside + v > frac * total {
                return r;
            }
            outside += v;
        }
        0.0
    }

    /// Bilinear value at `(x, y)` in window coordinates relative to the chief-ray point
    /// (`x` outward along the field's radius); 0 outside the window.
    #[inline]
    pub fn at(&self, x: f64, y: f64) -> f64 {
        let k = (self.m / 2) as f64;
        let fx = (x + self.chief_um - self.centre_um) / self.pitch_um + k;
        let fy = y / self.pitch_um + k;
        if !(fx >= 0.0 && fy >= 0.0) {
            return 0.0;
        }
        let (i, j) = (fx as usize, fy as usize);
        if i + 1 >= self.m || j + 1 >= self.m {
            return 0.0;
        }
        let (tx, ty) = (fx - i as f64, fy - j as f64);
        let r0 = j * self.m + i;
        let r1 = r0 + self.m;
        let v = &self.intensity;
        (1.0 - ty) * ((1.0 - tx) * v[r0] + tx * v[r0 + 1])
            + ty * ((1.0 - tx) * v[r1] + tx * v[r1 + 1])
    }
}

/// The coarse map of the light beyond the PSF window's reach: each plane-wave component where
/// its direction carries the beam (backsim's `stray` map).
#[derive(Debug, Clone)]
pub struct Landing {
    pub bin_um: f64,
    pub x0_um: f64,
    pub y0_um: f64,
    pub nx: usize,
    pub ny: usize,
    /// Power per bin, row-major `[y][x]` (PSF units x um^2).
    pub power: Vec<f64>,
}

/// Every PSF of one back-simulation: `psfs[wavelength][field]`, fields ascending from 0.
#[derive(Debug, Clone)]
pub struct Bank {
    pub dir: PathBuf,
    /// The object distance the PSFs were simulated for (mm; `mtf.json`'s
    /// `object_distance_mm`), None for an object at infinity (also when the key is absent, in
    /// files written before finite distances).
    pub object_distance_mm: Option<f64>,
    pub fields_deg: Vec<f64>,
    pub wavelengths_nm: Vec<f64>,
    pub psfs: Vec<Vec<BankPsf>>,
}

#[derive(Deserialize)]
struct File {
    fields: Vec<Case>,
    #[serde(default)]
    object_distance_mm: Option<f64>,
}

#[derive(Deserialize)]
struct Case {
    angle_deg: f64,
    wavelength_nm: f64,
    predicted_image_um: f64,
    power: Power,
    files: Vec<String>,
    psf_window: Option<Window>,
    stray: Option<LandingMeta>,
}

#[derive(Deserialize)]
struct Power {
    aperture: f64,
    zero_order: f64,
}

#[derive(Deserialize)]
struct Window {
    m: usize,
    pitch_um: f64,
    centre_um: [f64; 2],
}

#[derive(Deserialize)]
struct LandingMeta {
    bin_um: f64,
    x0_um: f64,
    y0_um: f64,
    nx: usize,
    ny: usize,
}

impl Bank {
    /// Read the bank in `dir` (a `backsim/` folder: `mtf.json` and the files it names).
    pub fn load(dir: &Path) -> Result<Bank> {
        let json = dir.join("mtf.json");
        let text = crate::io::read_text(&json)?;
        let f: File = serde_json::from_str(&text)
            .map_err(|e| Error::input(&json, format!("line {}", e.line()), e.to_string()))?;
        if let Some(d) = f.object_distance_mm {
            if !(d.is_finite() && d > 0.0) {
                return Err(Error::input(
                    &json,
                    "object_distance_mm",
                    format!("{d}: allowed: a finite distance > 0 mm, or null for a distant object"),
                ));
            }
        }
        let mut fields: Vec<f64> = Vec::new();
        let mut wls: Vec<f64> = Vec::new();
        for c in &f.fields {
            if !fields.contains(&c.angle_deg) {
                fields.push(c.angle_deg);
            }
            if !wls.contains(&c.wavelength_nm) {
                wls.push(c.wavelength_nm);
            }
        }
        fields.sort_by(f64::total_cmp);
        if fields.first() != Some(&0.0) || fields.iter().any(|a| !(0.0..90.0).contains(a)) {
            return Err(Error::input(
                &json,
                "fields",
                format!("field angles {fields:?}: allowed: from 0 deg (on axis), below 90 deg"),
            ));
        }
        let mut psfs = Vec::new();
        for &wl in &wls {
            let mut row = Vec::new();
            for &a in &fields {
                let (i, c) = f
                    .fields
                    .iter()
                    .enumerate()
                    .find(|(_, c)| c.angle_deg == a && c.wavelength_nm == wl)
                    .ok_or_else(|| {
                        Error::input(
                            &json,
                            "fields",
                            format!("no case at {a} deg, {wl} nm: the bank needs every field at every wavelength"),
                        )
                    })?;
                row.push(read_case(dir, &json, i, c)?);
            }
            psfs.push(row);
        }
        Ok(Bank {
            dir: dir.to_path_buf(),
            object_distance_mm: f.object_distance_mm,
            fields_deg: fields,
            wavelengths_nm: wls,
            psfs,
        })
    }

    /// Index of the wavelength `nm` in the bank (within 0.01 nm).
    pub fn wavelength(&self, nm: f64) -> Option<usize> {
        self.wavelengths_nm
            .iter()
            .position(|w| (w - nm).abs() < 0.01)
    }
}

fn read_case(dir: &Path, json: &Path, i: usize, c: &Case) -> Result<BankPsf> {
    let key = |k: &str| format!("fields[{i}].{k}");
    let missing = |k: &str| {
        Error::input(
            json,
            key(k),
            "missing: written before the render's bank existed; run `metafab backsim` again",
        )
    };
    let w = c.psf_window.as_ref().ok_or_else(|| missing("psf_window"))?;
    let l = c.stray.as_ref().ok_or_else(|| missing("stray"))?;
    let file = |stem: &str| {
        c.files
            .iter()
            .find(|f| f.starts_with(&format!("psf/{stem}_")) && f.ends_with(".npy"))
            .map(|f| dir.join(f))
            .ok_or_else(|| Error::input(json, key("files"), format!("no psf/{stem}_*.npy listed")))
    };
    let finite = [
        c.angle_deg,
        c.predicted_image_um,
        c.power.aperture,
        w.pitch_um,
        w.centre_um[0],
        l.bin_um,
        l.x0_um,
        l.y0_um,
    ]
    .iter()
    .all(|v| v.is_finite());
    if !finite
        || w.pitch_um <= 0.0
        || w.m < 3
        || w.m % 2 == 0
        || l.bin_um <= 0.0
        || l.nx == 0
        || l.ny == 0
        || c.power.aperture <= 0.0
    {
        return Err(Error::input(
            json,
            key("psf_window"),
            "allowed: finite numbers, an odd window of at least 3 samples, positive pitch, bins and aperture power",
        ));
    }
    let psf_path = file("psf")?;
    let intensity = read_map(&psf_path, [w.m, w.m], "psf_window.m")?;
    let land_path = file("stray")?;
    let power = read_map(&land_path, [l.ny, l.nx], "stray")?;
    Ok(BankPsf {
        field_deg: c.angle_deg,
        wavelength_nm: c.wavelength_nm,
        m: w.m,
        pitch_um: w.pitch_um,
        centre_um: w.centre_um[0],
        chief_um: c.predicted_image_um,
        intensity,
        aperture_power: c.power.aperture,
        zero_order: c.power.zero_order,
        stray: Landing {
            bin_um: l.bin_um,
            x0_um: l.x0_um,
            y0_um: l.y0_um,
            nx: l.nx,
            ny: l.ny,
            power,
        },
    })
}

/// An `.npy` of `shape` (as mtf.json's `what` gives it) holding finite values >= 0.
fn read_map(path: &Path, shape: [usize; 2], what: &str) -> Result<Vec<f64>> {
    let (got, v) = read_npy(path, MAX_NPY_BYTES)?;
    if got != shape || v.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
        return Err(Error::input(
            path,
            "shape",
            format!("{got:?}: allowed: {shape:?} (mtf.json's {what}) of finite values >= 0"),
        ));
    }
    Ok(v)
}
