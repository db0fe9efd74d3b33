//! Image quality of a restoration (or of the flat-fielded capture) against the ideal image
//! (`render::model::Model::ideal`), on the largest centred square the scene covers: PSNR and
//! SSIM (peak and data range 1, white), per scene the figure it was drawn for: the bar
//! target's Michelson contrast at the centre and at 60 deg on the diagonal (the seed's
//! "centre" and "edge"), MTF50 from the slanted edge (ISO 12233 style) and from the Siemens
//! star at the centre, and CIEDE2000 over the colour bars. Colours are compared in the
//! sensor's channel space (both images are the channels' signals relative to white), so
//! Delta E measures what the restoration does to colour, not the sensor's colour rendering.

use super::metrics::contrast::{michelson, Bars, Window};
use super::metrics::edge_mtf::{slanted_edge, Roi};
use super::metrics::patches::{patch_delta_e, Rect, Whites};
use super::metrics::psnr::psnr_rgb;
use super::metrics::ssim::ssim_rgb;
use super::metrics::star_mtf::{self, siemens_star, MIN_PIXELS_PER_CYCLE};
use super::metrics::{Plane, Rgb};
use crate::error::Result;
use crate::render::field::HeightCurve;
use crate::render::model::Model;
use crate::render::scene::Scene;
use serde::Serialize;

/// The figures of one image.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct Quality {
    pub psnr_db: f64,
    pub ssim: f64,
    pub ssim_channels: [f64; 3],
    /// Bar target: contrast per channel (R, G, B) at the centre and at 60 deg.
    pub contrast_centre: Option<[f64; 3]>,
    pub contrast_edge: Option<[f64; 3]>,
    /// Slanted edge and Siemens star at the centre: MTF50 (cycles/mm, G channel).
    pub mtf50_edge_cycles_per_mm: Option<f64>,
    pub mtf50_star_cycles_per_mm: Option<f64>,
    /// Slanted edge: MTF at half the Nyquist frequency (0.25 cycles/pixel), G channel.
    #[serde(default)]
    pub mtf_edge_half_nyquist: Option<f64>,
    /// Colour bars: mean CIEDE2000.
    pub delta_e00: Option<f64>,
}

/// Where a scene's figures are measured, on the model's grid.
#[derive(Debug, Clone)]
pub struct Layout {
    /// The crop: `side` pixels from (`x0`, `x0`).
    pub x0: usize,
    pub side: usize,
    pub kind: String,
    centre: (usize, usize),
    edge: Option<(usize, usize)>,
    bar_half: usize,
    patches: Vec<Rect>,
    pixel_um: f64,
}

/// Pixel (x, y) where scene point (sx, sy) lands in the reference geometry.
fn scene_to_pixel(
    scene: &Scene,
    curve: &HeightCurve,
    model: &Model,
    sx: f64,
    sy: f64,
) -> (f64, f64) {
    let (dx, dy) = (
        sx - 0.5 * scene.width as f64,
        sy - 0.5 * scene.height as f64,
    );
    let rho = dx.hypot(dy);
    let t = scene.theta_of(rho);
    let r = curve.eval(t.min(curve.theta_max())).0 / model.pixel_um;
    let c = 0.5 * model.pixels as f64;
    if rho > 0.0 {
        (c + r * dx / rho, c + r * dy / rho)
    } else {
        (c, c)
    }
}

impl Layout {
    /// The layout of `scene` (a built-in's name decides its figures) on `model`.
    pub fn new(scene: &Scene, curve: &HeightCurve, model: &Model) -> Layout {
        let n = model.pixels;
        let c = n / 2;
        // The crop: the largest centred square whose border lands inside the scene.
        let inside = |x: usize, y: usize| -> bool {
            let p = y * n + x;
            let t = model.theta[p];
            if !t.is_finite() {
                return false;
            }
            let rho = scene.rho_of(t);
            let (sx, sy) = (
                0.5 * scene.width as f64 + rho * model.phi[p].cos(),
                0.5 * scene.height as f64 + rho * model.phi[p].sin(),
            );
            sx >= 0.0 && sy >= 0.0 && sx <= scene.width as f64 && sy <= scene.height as f64
        };
        let mut half = c.saturating_sub(1);
        while half > 8 {
            let (lo, hi) = (c - half, c + half - 1);
            let ok =
                (lo..=hi).all(|i| inside(i, lo) && inside(i, hi) && inside(lo, i) && inside(hi, i));
            if ok {
                break;
            }
            half -= 1;
        }
        let kind = scene.name.trim_start_matches("builtin:").to_string();
        let mut l = Layout {
            x0: c - half,
            side: 2 * half,
            kind: kind.clone(),
            centre: (c, c),
            edge: None,
            bar_half: 12,
            patches: Vec::new(),
            pixel_um: model.pixel_um,
        };
        if kind == "bars" && curve.theta_max() >= 60f64.to_radians() - 1e-9 {
            let d = (curve.eval(60f64.to_radians()).0 / std::f64::consts::SQRT_2 / model.pixel_um)
                .round() as usize;
            if c + d + l.bar_half < n {
                l.edge = Some((c + d, c + d));
            }
        }
        if kind == "colour-bars" {
            let w = scene.width as f64 / 8.0;
            for k in 0..8 {
                let sx = (k as f64 + 0.5) * w;
                let sy = 0.5 * scene.height as f64;
                let (px, py) = scene_to_pixel(scene, curve, model, sx, sy);
                let (ax, _) = scene_to_pixel(scene, curve, model, sx - 0.25 * w, sy);
                let hw = ((px - ax).abs().floor() as usize).max(1);
                l.patches.push(Rect {
                    column: (px as usize).saturating_sub(hw),
                    row: (py as usize).saturating_sub(hw),
                    width: 2 * hw,
                    height: 2 * hw,
                });
            }
        }
        l
    }

    fn crop(&self, img: &[Vec<f64>; 3], n: usize) -> [Vec<f64>; 3] {
        let s = self.side;
        [0, 1, 2].map(|c| {
            (0..s * s)
                .map(|i| img[c][(self.x0 + i / s) * n + self.x0 + i % s])
                .collect()
        })
    }

    /// The figures of `img` against `reference` (both on the model's grid, `n` a side).
    pub fn measure(
        &self,
        img: &[Vec<f64>; 3],
        reference: &[Vec<f64>; 3],
        n: usize,
    ) -> Result<Quality> {
        let (a, b) = (self.crop(img, n), self.crop(reference, n));
        let (ra, rb) = (
            Rgb::square(&a, self.side, "restored")?,
            Rgb::square(&b, self.side, "ideal")?,
        );
        let ssim = ssim_rgb(&ra, &rb, 1.0)?;
        let mut q = Quality {
            psnr_db: psnr_rgb(&ra, &rb, 1.0)?,
            ssim: ssim.mean,
            ssim_channels: ssim.channels,
            contrast_centre: None,
            contrast_edge: None,
            mtf50_edge_cycles_per_mm: None,
            mtf50_star_cycles_per_mm: None,
            mtf_edge_half_nyquist: None,
            delta_e00: None,
        };
        let full = Rgb::square(img, n, "restored")?;
        let contrast = |(x, y): (usize, usize)| -> Result<[f64; 3]> {
            let mut out = [0.0; 3];
            for (c, o) in out.iter_mut().enumerate() {
                *o = michelson(
                    &full.channel(c),
                    Window {
                        column: x,
                        row: y,
                        half: self.bar_half,
                    },
                    Bars::Vertical,
                )?;
            }
            Ok(out)
        };
        if self.kind == "bars" {
            q.contrast_centre = Some(contrast(self.centre)?);
            if let Some(e) = self.edge {
                q.contrast_edge = Some(contrast(e)?);
            }
        }
        if self.kind == "edge" || self.kind == "slanted-edge" {
            let (m50, half) = self.edge_mtf(&full.channel(1))?;
            q.mtf50_edge_cycles_per_mm = m50;
            q.mtf_edge_half_nyquist = Some(half);
        }
        if self.kind == "star" {
            q.mtf50_star_cycles_per_mm = self.star_mtf50(&full.channel(1))?;
        }
        if self.kind == "colour-bars" && !self.patches.is_empty() {
            let refr = Rgb::square(reference, n, "ideal")?;
            let e = patch_delta_e(
                &full,
                &refr,
                Whites {
                    image: [1.0; 3],
                    reference: [1.0; 3],
                },
                &self.patches,
            )?;
            q.delta_e00 = Some(e.mean);
        }
        Ok(q)
    }

    /// The slanted edge through the centre (the built-in `edge`, 5 deg from vertical): a 40 x
    /// 80 pixel region of interest about the centre.
    /// MTF50 (cycles/mm; null when the MTF stays above 0.5 up to Nyquist, where the edge
    /// method's curve stops meaning anything) and the MTF at half Nyquist.
    fn edge_mtf(&self, g: &Plane) -> Result<(Option<f64>, f64)> {
        let (cx, cy) = self.centre;
        let roi = Roi {
            x0: cx.saturating_sub(20),
            y0: cy.saturating_sub(40),
            width: 40,
            height: 80,
        };
        let e = slanted_edge(g, roi)?;
        let at = |f0: f64| -> f64 {
            let k = e
                .frequencies
                .partition_point(|&f| f < f0)
                .clamp(1, e.frequencies.len() - 1);
            let (fa, fb) = (e.frequencies[k - 1], e.frequencies[k]);
            let t = if fb > fa { (f0 - fa) / (fb - fa) } else { 0.0 };
            (1.0 - t) * e.mtf[k - 1] + t * e.mtf[k]
        };
        Ok((
            e.mtf50
                .filter(|&f| f <= 0.5)
                .map(|f| f / self.pixel_um * 1000.0),
            at(0.25),
        ))
    }

    /// The Siemens star at the centre (the built-in `star`, 36 cycles): circles from where a
    /// cycle spans 4 pixels out to 90 % of the crop's half side.
    fn star_mtf50(&self, g: &Plane) -> Result<Option<f64>> {
        let cycles = 36usize;
        let r_min = (cycles as f64 * MIN_PIXELS_PER_CYCLE / std::f64::consts::TAU).ceil();
        let r_max = 0.45 * self.side as f64;
        if r_max <= r_min + 2.0 {
            return Ok(None);
        }
        let radii = star_mtf::radii(r_min, r_max, 12)?;
        let c = (self.centre.0 as f64, self.centre.1 as f64);
        let st = siemens_star(g, c, cycles, &radii)?;
        Ok(st.mtf50.map(|f| f / self.pixel_um * 1000.0))
    }
}
