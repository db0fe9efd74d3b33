//! The random per-post diameter error: every post of a sample gets its own diameter error,
//! drawn independently of its neighbours from a Gaussian of the sample's sigma (on top of the
//! sample's global bias).
//!
//! The engine multiplies each site by its post's table entry, so the error is carried as
//! *levels*: the Gaussian is replaced by its `L`-point Gauss-Hermite rule ([`GaussLevels`]:
//! nodes `z_l`, weights `w_l`, exact for every moment up to `2L - 1`, so the variance is
//! sigma^2 exactly for `L >= 2`). Post `k` at level `l` is the library entry `k L + l`, solved
//! at bias `b + sigma z_l` ([`interleave`] of the `L` assembled libraries), and each site draws
//! its level with probability `w_l` from a hash of (sample key, site) ([`PerPostSource`]): no
//! per-site table is stored, a site's level is the same in every window and on every thread.
//!
//! Where it stops being right: the table of one level is the response of a lattice of
//! *identical* posts at that diameter (RCWA is periodic), so a post's scattering is taken as
//! its local-periodic response; coupling to neighbours of other diameters is not modelled (the
//! same local-periodic approximation the design's lookup makes). Levels beyond the solved bias
//! grid are refused, never clamped.

use crate::error::{Error, Result};
use crate::mask::{PostSource, NO_POST};
use crate::pdk::Library;
use rayon::prelude::*;

/// The `L`-point Gauss-Hermite rule of the standard normal distribution.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussLevels {
    /// Nodes, ascending (units of sigma).
    pub nodes: Vec<f64>,
    /// Weights (probabilities), summing to 1.
    pub weights: Vec<f64>,
    /// Cumulative weights as 32-bit thresholds: site draws `u < thresholds[l]` pick level `l`.
    thresholds: Vec<u64>,
}

impl GaussLevels {
    /// Golub-Welsch: the nodes are the eigenvalues of the Jacobi matrix of the probabilists'
    /// Hermite polynomials (zero diagonal, off-diagonal sqrt(k)), the weights the squared
    /// first components of its unit eigenvectors.
    pub fn new(levels: usize) -> Result<GaussLevels> {
        if !(1..=64).contains(&levels) {
            return Err(Error::input(
                "tolerance",
                "model.post_levels",
                format!("{levels} (allowed: 1 to 64)"),
            ));
        }
        let j = nalgebra::DMatrix::from_fn(levels, levels, |r, c| {
            if r + 1 == c || c + 1 == r {
                (r.max(c) as f64).sqrt()
            } else {
                0.0
            }
        });
        let eig = nalgebra::SymmetricEigen::new(j);
        let mut pairs: Vec<(f64, f64)> = (0..levels)
            .map(|k| (eig.eigenvalues[k], eig.eigenvectors[(0, k)].powi(2)))
            .collect();
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Symmetrise (the rule is symmetric; the solver's rounding is not), so the mean is 0.
        let n = pairs.len();
        for k in 0..n / 2 {
            let (a, b) = (pairs[k], pairs[n - 1 - k]);
            let z = 0.5 * (b.0 - a.0);
            let w = 0.5 * (a.1 + b.1);
            pairs[k] = (-z, w);
            pairs[n - 1 - k] = (z, w);
        }
        if n % 2 == 1 {
            pairs[n / 2].0 = 0.0;
        }
        let total: f64 = pairs.iter().map(|p| p.1).sum();
        let weights: Vec<f64> = pairs.iter().map(|p| p.1 / total).collect();
        let mut acc = 0.0;
        let mut thresholds: Vec<u64> = weights
            .iter()
            .map(|w| {
                acc += w;
                (acc * 4_294_967_296.0).round() as u64
            })
            .collect();
        *thresholds.last_mut().expect("levels >= 1") = 1 << 32;
        Ok(GaussLevels {
            nodes: pairs.iter().map(|p| p.0).collect(),
            weights,
            thresholds,
        })
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The largest |node| (units of sigma): how far the bias grid must reach.
    pub fn reach(&self) -> f64 {
        self.nodes.iter().fold(0.0, |m, z| m.max(z.abs()))
    }

    /// The level of a site whose hash is `h`.
    #[inline]
    fn level(&self, h: u64) -> u8 {
        let u = h >> 32;
        self.thresholds.partition_point(|&t| t <= u) as u8
    }
}

/// SplitMix64's finaliser: a site's hash from the sample's key and its indices.
#[inline]
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[inline]
fn site_hash(key: u64, i: i64, j: i64) -> u64 {
    mix(mix(key ^ mix(i as u64).wrapping_add(0x9E37_79B9_7F4A_7C15)) ^ (j as u64))
}

/// The masks' posts with a level per site: the post `k` at site `(i, j)` becomes library
/// entry `k L + level(i, j)` of the [`interleave`]d library.
pub struct PerPostSource<'a> {
    pub inner: &'a dyn PostSource,
    pub levels: &'a GaussLevels,
    /// The sample's key: another key, another pattern of errors.
    pub key: u64,
}

impl PerPostSource<'_> {
    /// The level of site `(i, j)`.
    pub fn level_at(&self, i: i64, j: i64) -> u8 {
        self.levels.level(site_hash(self.key, i, j))
    }

    fn map(&self, k: u8, i: i64, j: i64) -> u8 {
        if k == NO_POST {
            return NO_POST;
        }
        k * self.levels.len() as u8 + self.level_at(i, j)
    }
}

impl PostSource for PerPostSource<'_> {
    fn pitch_um(&self) -> f64 {
        self.inner.pitch_um()
    }
    fn post_count(&self) -> usize {
        self.inner.post_count() * self.levels.len()
    }
    fn describe(&self) -> String {
        format!(
            "{}, each post at one of {} diameter-error levels (Gauss-Hermite)",
            self.inner.describe(),
            self.levels.len()
        )
    }
    fn post_at(&self, i: i64, j: i64) -> u8 {
        self.map(self.inner.post_at(i, j), i, j)
    }
    fn fill(&self, i0: i64, j0: i64, n: usize, out: &mut [u8]) -> Result<()> {
        self.inner.fill(i0, j0, n, out)?;
        out.par_chunks_mut(n.max(1))
            .enumerate()
            .for_each(|(j, row)| {
                for (i, v) in row.iter_mut().enumerate() {
                    *v = self.map(*v, i0 + i as i64, j0 + j as i64);
                }
            });
        Ok(())
    }
}

/// The most library entries a post index can name (`NO_POST` is reserved).
pub const MAX_ENTRIES: usize = NO_POST as usize;

/// One library of `posts x L` entries: entry `k L + l` is post `k` of `levels[l]` (every
/// table is indexed by post first). The libraries must share their axes (they come from one
/// nominal library).
pub fn interleave(levels: &[Library]) -> Result<Library> {
    let first = levels
        .first()
        .ok_or_else(|| Error::numerical("tolerance", "per-post levels: no library".to_string()))?;
    let (np, nl) = (first.posts.len(), levels.len());
    if np * nl > MAX_ENTRIES {
        return Err(Error::input(
            "tolerance",
            "model.post_levels",
            format!(
                "{nl} levels x {np} posts = {} entries (allowed: at most {MAX_ENTRIES})",
                np * nl
            ),
        ));
    }
    let same_axes = levels.iter().all(|l| {
        l.posts.len() == np
            && l.table.wavelengths_um == first.table.wavelengths_um
            && l.table.angles_deg == first.table.angles_deg
            && l.layer.is_some() == first.layer.is_some()
    });
    if !same_axes {
        return Err(Error::numerical(
            "tolerance",
            "per-post levels: libraries on different axes".to_string(),
        ));
    }
    fn pick<T: Clone>(levels: &[Library], np: usize, f: impl Fn(&Library) -> &Vec<T>) -> Vec<T> {
        (0..np)
            .flat_map(|k| levels.iter().map(move |l| (l, k)))
            .map(|(l, k)| f(l)[k].clone())
            .collect()
    }
    let mut out = first.clone();
    out.posts = pick(levels, np, |l| &l.posts);
    out.table.te = pick(levels, np, |l| &l.table.te);
    out.table.tm = pick(levels, np, |l| &l.table.tm);
    if let Some(layer) = out.layer.as_mut() {
        fn lay(l: &Library) -> &crate::pdk::LayerTables {
            l.layer.as_ref().expect("checked")
        }
        layer.t_te = pick(levels, np, |l| &lay(l).t_te);
        layer.t_tm = pick(levels, np, |l| &lay(l).t_tm);
        layer.r_te = pick(levels, np, |l| &lay(l).r_te);
        layer.r_tm = pick(levels, np, |l| &lay(l).r_tm);
    }
    out.convergence = None;
    out.material_source = format!(
        "{}; {nl} per-post diameter-error levels per post (entry k x {nl} + level)",
        first.material_source
    );
    Ok(out)
}

/// Each post's tables averaged over `levels`' libraries with their weights: the ensemble mean
/// of a post's complex transmission (its coherent part). Post entries (phase, transmission)
/// are the zero level's.
pub fn mean_field(libs: &[Library], levels: &GaussLevels) -> Result<Library> {
    if libs.len() != levels.len() || libs.is_empty() {
        return Err(Error::numerical(
            "tolerance",
            "per-post mean field: one library per level needed".to_string(),
        ));
    }
    type T3 = Vec<Vec<Vec<[f64; 2]>>>;
    let avg = |f: &dyn Fn(&Library) -> &T3| -> T3 {
        let mut out = f(&libs[0]).clone();
        for (p, wrow) in out.iter_mut().enumerate() {
            for (w, arow) in wrow.iter_mut().enumerate() {
                for (a, v) in arow.iter_mut().enumerate() {
                    let mut acc = [0.0, 0.0];
                    for (l, wt) in libs.iter().zip(&levels.weights) {
                        let x = f(l)[p][w][a];
                        acc[0] += wt * x[0];
                        acc[1] += wt * x[1];
                    }
                    *v = acc;
                }
            }
        }
        out
    };
    let mut out = libs[levels.len() / 2].clone();
    out.table.te = avg(&|l| &l.table.te);
    out.table.tm = avg(&|l| &l.table.tm);
    if out.layer.is_some() {
        fn lay(l: &Library) -> &crate::pdk::LayerTables {
            l.layer
                .as_ref()
                .expect("assembled libraries carry layer tables")
        }
        let layer = crate::pdk::LayerTables {
            t_te: avg(&|l| &lay(l).t_te),
            t_tm: avg(&|l| &lay(l).t_tm),
            r_te: avg(&|l| &lay(l).r_te),
            r_tm: avg(&|l| &lay(l).r_tm),
        };
        out.layer = Some(layer);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_hermite_levels_hold_the_normal_moments() {
        // Exact for moments up to 2L - 1: mean 0, variance 1, fourth moment 3 (L >= 3).
        for l in [1usize, 2, 3, 5, 7, 12] {
            let g = GaussLevels::new(l).unwrap();
            let m = |p: i32| -> f64 {
                g.nodes
                    .iter()
                    .zip(&g.weights)
                    .map(|(z, w)| w * z.powi(p))
                    .sum()
            };
            assert!((m(0) - 1.0).abs() < 1e-13, "L {l}");
            assert!(m(1).abs() < 1e-13, "L {l}");
            if l >= 2 {
                assert!((m(2) - 1.0).abs() < 1e-12, "L {l}: {}", m(2));
            }
            if l >= 3 {
                assert!((m(4) - 3.0).abs() < 1e-11, "L {l}: {}", m(4));
            }
        }
        // The 3-point rule in closed form: nodes 0, +-sqrt 3, weights 2/3, 1/6.
        let g = GaussLevels::new(3).unwrap();
        assert!((g.nodes[2] - 3f64.sqrt()).abs() < 1e-13);
        assert!((g.weights[1] - 2.0 / 3.0).abs() < 1e-13);
        assert!(GaussLevels::new(0).is_err() && GaussLevels::new(65).is_err());
    }

    #[test]
    fn sites_draw_each_level_with_its_weight() {
        struct One;
        impl PostSource for One {
            fn pitch_um(&self) -> f64 {
                0.2
            }
            fn post_count(&self) -> usize {
                2
            }
            fn describe(&self) -> String {
                "test".into()
            }
            fn post_at(&self, i: i64, _: i64) -> u8 {
                if i < 0 {
                    NO_POST
                } else {
                    1
                }
            }
        }
        let g = GaussLevels::new(5).unwrap();
        let s = PerPostSource {
            inner: &One,
            levels: &g,
            key: 42,
        };
        let n = 400usize;
        let mut out = vec![0u8; n * n];
        s.fill(0, -200, n, &mut out).unwrap();
        let mut count = [0usize; 5];
        for &v in &out {
            assert!(
                (5..10).contains(&v),
                "post 1's levels are entries 5 to 9: {v}"
            );
            count[v as usize - 5] += 1;
        }
        // 160 000 sites: each level's share within 4 binomial standard deviations.
        let total = (n * n) as f64;
        for (c, w) in count.iter().zip(&g.weights) {
            let sd = (w * (1.0 - w) / total).sqrt();
            assert!(
                (*c as f64 / total - w).abs() < 4.0 * sd + 1e-12,
                "{c} of {total} vs {w}"
            );
        }
        // The fill is post_at's, site by site; no post stays no post; another key, another
        // pattern.
        assert_eq!(out[7 * n + 3], s.post_at(3, -200 + 7));
        assert_eq!(s.post_at(-1, 0), NO_POST);
        let t = PerPostSource { key: 43, ..s };
        let mut other = vec![0u8; n * n];
        t.fill(0, -200, n, &mut other).unwrap();
        assert_ne!(out, other);
    }
}
