//! The one trait for "the post at lattice site (i, j)": layout's lookup implements it
//! (`layout::lattice::SiteChooser`), the masks read back implement it ([`super::MaskPosts`]),
//! and the back-simulation's design-phase fallback implements it. The back-simulation consumes
//! any of them, so a test can compare what layout meant with what the GDS holds, site by site.

use crate::error::Result;
use rayon::prelude::*;

/// Marker of a lattice site without a post (outside the metasurface).
pub const NO_POST: u8 = u8::MAX;

/// Where the posts come from: the library post index at each lattice site.
pub trait PostSource: Sync {
    /// Lattice pitch (um); sites sit at (i p, j p).
    fn pitch_um(&self) -> f64;
    /// Number of library posts the source refers to (indices 0..count).
    fn post_count(&self) -> usize;
    /// One line describing the source (for reports).
    fn describe(&self) -> String;
    /// The library post at site (i, j), [`NO_POST`] where there is none.
    fn post_at(&self, i: i64, j: i64) -> u8;
    /// Fill `out[j * n + i]` with the post index at site (i0 + i, j0 + j), [`NO_POST`] where
    /// there is none (rows in parallel; a source may do it faster).
    fn fill(&self, i0: i64, j0: i64, n: usize, out: &mut [u8]) -> Result<()> {
        out.par_chunks_mut(n.max(1))
            .enumerate()
            .for_each(|(j, row)| {
                for (i, v) in row.iter_mut().enumerate() {
                    *v = self.post_at(i0 + i as i64, j0 + j as i64);
                }
            });
        Ok(())
    }
}
