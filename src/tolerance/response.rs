//! The PDK's response to the process errors: the post layer solved by RCWA on a grid of
//! global biases (once; cached in `tolerance/response.json` under the library's sha256), and
//! a sample's library assembled from it: the layer interpolated between the two grid biases
//! either side (complex linear in the bias), composed with the sample's cover analytically
//! (no further solve). At a bias on the grid and the nominal cover the assembled library is
//! the fabricated one of `pdk::build::fabricated` bit for bit; at zero error the nominal
//! library itself is used (the two agree to the solver's rounding, 1e-9, tests/twin.rs).
//!
//! Where it stops being right: between grid points the interpolation error grows with the
//! tables' curvature in diameter, largest near a post's resonance (post 5 of si_lowloss,
//! whose transmission swings from 0.55 to 0.85 over 5 nm); `examples/tolerance_response.rs`
//! charts it against the step.

use crate::error::{Error, Result};
use crate::material::Material;
use crate::pdk::build::fabricated::{self, FabricatedLayer};
use crate::pdk::build::tables::{LayerRaw, Raw};
use crate::pdk::{Library, Pdk};
use crate::progress::Progress;
use faer::c64;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The layer at each grid bias, and what assembling needs.
pub struct Response {
    pub nominal: Library,
    /// The post material and the nominal phase reference (`None` when the model varies
    /// neither bias nor cover: every sample is then the nominal library, and no solve runs).
    assembly: Option<(Material, c64)>,
    /// Sorted by bias, equally spaced.
    pub grid: Vec<FabricatedLayer>,
    pub nominal_cover_um: f64,
    /// Whether the grid came from the cache.
    pub reused: bool,
}

/// Cache file: the key it was solved for and each layer as f64 bit patterns (exact).
#[derive(Serialize, Deserialize)]
struct CacheFile {
    key: serde_json::Value,
    layers: Vec<CachedLayer>,
}

#[derive(Serialize, Deserialize)]
struct CachedLayer {
    bias_nm: f64,
    wavelengths_um: Vec<f64>,
    /// `[post, wavelength, angle]`.
    shape: [usize; 3],
    /// t_te, t_tm, r_te, r_tm, each re/im bit patterns in order.
    bits: [Vec<u64>; 4],
}

fn flatten(r: &Raw) -> Vec<u64> {
    r.iter()
        .flatten()
        .flatten()
        .flat_map(|z| [z.re.to_bits(), z.im.to_bits()])
        .collect()
}

fn unflatten(b: &[u64], [np, nw, na]: [usize; 3]) -> Option<Raw> {
    if b.len() != 2 * np * nw * na {
        return None;
    }
    let v = |k: usize| c64::new(f64::from_bits(b[2 * k]), f64::from_bits(b[2 * k + 1]));
    Some(
        (0..np)
            .map(|p| {
                (0..nw)
                    .map(|w| (0..na).map(|a| v((p * nw + w) * na + a)).collect())
                    .collect()
            })
            .collect(),
    )
}

/// The grid of biases covering +-`range_nm` with `step_nm` (always including 0).
pub fn bias_grid(range_nm: f64, step_nm: f64) -> Vec<f64> {
    let k = (range_nm / step_nm - 1e-9).ceil().max(0.0) as i64;
    (-k..=k).map(|i| i as f64 * step_nm).collect()
}

impl Response {
    /// Solve (or reuse from `cache`) the layer at every grid bias for `wavelength_um`; no
    /// grid when neither the bias (`range_nm`) nor the cover (`cover_range_um`) varies.
    pub fn build(
        pdk: &Pdk,
        range_nm: f64,
        cover_range_um: f64,
        step_nm: f64,
        wavelength_um: f64,
        cache: &Path,
        progress: &Progress,
    ) -> Result<Response> {
        let nominal = pdk.library.clone();
        let nominal_cover_um = fabricated::nominal_cover_um(&nominal);
        if range_nm == 0.0 && cover_range_um == 0.0 {
            return Ok(Response {
                nominal,
                assembly: None,
                grid: Vec::new(),
                nominal_cover_um,
                reused: false,
            });
        }
        let (_, post) = crate::pdk::build::materials::load_for(&nominal.material, &pdk.dir)?;
        let biases = bias_grid(range_nm, step_nm);
        let wls = fabricated::bracketing_wavelengths(&nominal, &[wavelength_um])?;
        // The cache is keyed on what a layer depends on (the library, its material, the
        // wavelengths); each layer is kept under its own bias, so a wider grid solves only
        // the biases it adds.
        let key = |stored: &[f64]| {
            serde_json::json!({
                "library_sha256": pdk.library_sha256,
                "material": nominal.material,
                "biases_nm": stored,
                "wavelengths_um": wls,
                "version": 1,
            })
        };
        let mut stored: Vec<FabricatedLayer> = std::fs::read(cache)
            .ok()
            .and_then(|b| serde_json::from_slice::<CacheFile>(&b).ok())
            .filter(|c| {
                let listed: Vec<f64> = c.layers.iter().map(|l| l.bias_nm).collect();
                c.key == key(&listed)
            })
            .and_then(|c| {
                c.layers
                    .into_iter()
                    .map(|l| {
                        let [a, b, d, e] = &l.bits;
                        Some(FabricatedLayer {
                            bias_nm: l.bias_nm,
                            wavelengths_um: l.wavelengths_um,
                            layer: LayerRaw {
                                t_te: unflatten(a, l.shape)?,
                                t_tm: unflatten(b, l.shape)?,
                                r_te: unflatten(d, l.shape)?,
                                r_tm: unflatten(e, l.shape)?,
                            },
                        })
                    })
                    .collect::<Option<Vec<_>>>()
            })
            .unwrap_or_default();
        stored.retain(|l| l.wavelengths_um == wls);
        let rot = fabricated::nominal_reference(&nominal, post.clone())?;
        let missing: Vec<f64> = biases
            .iter()
            .copied()
            .filter(|b| !stored.iter().any(|l| l.bias_nm.to_bits() == b.to_bits()))
            .collect();
        for (k, &b) in missing.iter().enumerate() {
            progress.set_message(&format!(
                "tolerance: RCWA at bias {b:+.2} nm ({}/{})",
                k + 1,
                missing.len()
            ));
            stored.push(fabricated::fabricated_layer(
                &nominal,
                post.clone(),
                b,
                &[wavelength_um],
                progress,
            )?);
        }
        stored.sort_by(|a, b| a.bias_nm.total_cmp(&b.bias_nm));
        if !missing.is_empty() {
            let listed: Vec<f64> = stored.iter().map(|l| l.bias_nm).collect();
            let file = CacheFile {
                key: key(&listed),
                layers: stored
                    .iter()
                    .map(|g| {
                        let l = &g.layer;
                        CachedLayer {
                            bias_nm: g.bias_nm,
                            wavelengths_um: g.wavelengths_um.clone(),
                            shape: [l.t_te.len(), l.t_te[0].len(), l.t_te[0][0].len()],
                            bits: [
                                flatten(&l.t_te),
                                flatten(&l.t_tm),
                                flatten(&l.r_te),
                                flatten(&l.r_tm),
                            ],
                        }
                    })
                    .collect(),
            };
            if let Some(d) = cache.parent() {
                std::fs::create_dir_all(d).map_err(|e| Error::io(d, e))?;
            }
            crate::io::write_json(cache, &file)?;
        }
        let grid: Vec<FabricatedLayer> = stored
            .into_iter()
            .filter(|l| biases.iter().any(|b| b.to_bits() == l.bias_nm.to_bits()))
            .collect();
        Ok(Response {
            nominal,
            assembly: Some((post, rot)),
            grid,
            nominal_cover_um,
            reused: missing.is_empty(),
        })
    }

    /// The library of posts `bias_nm` wider than drawn under `cover_um` of SiO2: the nominal
    /// library itself at zero error, else assembled from the grid.
    pub fn library(&self, bias_nm: f64, cover_um: f64) -> Result<Library> {
        if bias_nm == 0.0 && cover_um == self.nominal_cover_um {
            return Ok(self.nominal.clone());
        }
        self.assembled(bias_nm, cover_um)
    }

    /// The per-post error's libraries: one per level of `levels`, at `bias_nm + sigma_nm z_l`
    /// under `cover_um`, every one assembled from the grid (so all share one set of axes,
    /// even a level at zero error).
    pub fn level_libraries(
        &self,
        bias_nm: f64,
        sigma_nm: f64,
        cover_um: f64,
        levels: &super::per_post::GaussLevels,
    ) -> Result<Vec<Library>> {
        levels
            .nodes
            .iter()
            .map(|z| self.assembled(bias_nm + sigma_nm * z, cover_um))
            .collect()
    }

    /// The library assembled from the grid at `bias_nm` and `cover_um` (no shortcut).
    fn assembled(&self, bias_nm: f64, cover_um: f64) -> Result<Library> {
        let Some((post, rot)) = &self.assembly else {
            return Err(Error::input(
                "tolerance",
                "model",
                "a process error was drawn from a model that varies neither bias nor cover",
            ));
        };
        let (lo, hi) = (self.grid[0].bias_nm, self.grid[self.grid.len() - 1].bias_nm);
        if !(bias_nm >= lo - 1e-9 && bias_nm <= hi + 1e-9) {
            return Err(Error::input(
                "tolerance",
                "bias_nm",
                format!("{bias_nm} nm is outside the solved grid ({lo} to {hi} nm)"),
            ));
        }
        let layer = if self.grid.len() == 1 {
            self.grid[0].clone()
        } else {
            let step = self.grid[1].bias_nm - self.grid[0].bias_nm;
            let x = ((bias_nm - lo) / step).clamp(0.0, (self.grid.len() - 1) as f64);
            let i = (x.floor() as usize).min(self.grid.len() - 2);
            let f = x - i as f64;
            FabricatedLayer::lerp(&self.grid[i], &self.grid[i + 1], f)
        };
        fabricated::assemble(&self.nominal, post.clone(), &layer, cover_um, *rot)
    }
}
