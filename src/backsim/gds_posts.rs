//! Posts read from the masks as written: the verify stage's GDS reader walks the hierarchy of
//! `metasurface.gds` once (no flattening) and places every post on the lattice site grid;
//! each distinct post shape is matched to a library post by its area-equivalent diameter and
//! vertex count. A shape that matches no library post, or a dbu / pitch that disagrees with
//! the PDK, is a one-line error ("masks do not match the PDK"). Off-lattice ("irregular")
//! posts are counted and left out of the simulation (the verify report lists them).

use super::metasurface::{PostSource, NO_POST};
use crate::error::{Error, Result};
use crate::pdk::Pdk;
use crate::verify::drc::shapes::{Match, ShapeTable};
use crate::verify::drc::sites::{decode, place, PlaceLimits, SiteGrid};
use crate::gds::read::{gds_error, Hierarchy};
use crate::verify::VerifyOptions;
use rayon::prelude::*;
use std::path::Path;

/// The post grid of a metasurface GDS.
pub struct GdsPosts {
    grid: SiteGrid,
    /// Library post of each shape id.
    shape_post: Vec<u8>,
    pitch_um: f64,
    posts: u64,
    irregular: u64,
    file: String,
    library_posts: usize,
}

impl GdsPosts {
    /// Read `path` against `pdk`.
    pub fn read(path: &Path, pdk: &Pdk, metasurface_diameter_um: f64) -> Result<Self> {
        let opts = VerifyOptions::default();
        let dbu_nm = pdk.rules.dbu_nm as f64;
        let lib = crate::verify::read_gds(path, &opts, dbu_nm)?;
        let h = Hierarchy::new(&lib, None, &opts.walk).map_err(|e| gds_error(path, e))?;
        let l = pdk.rules.layer("posts")?;
        let shapes = ShapeTable::build(
            &lib,
            (l.layer, l.datatype),
            &pdk.library,
            pdk.rules.post_vertices as usize,
            opts.library_match_tol_nm,
            dbu_nm,
        );
        let mut shape_post = Vec::with_capacity(shapes.shapes.len());
        for s in &shapes.shapes {
            match &s.matched {
                Match::Post(k, _) => shape_post.push(*k as u8),
                Match::None(why) => {
                    return Err(Error::input(
                        path,
                        format!("cell `{}`", lib.cells[s.cell].name),
                        format!(
                            "masks do not match the PDK library `{}`: {why}",
                            pdk.library.material
                        ),
                    ))
                }
            }
        }
        let pitch_nm = pdk.library.cell.pitch_um * 1000.0;
        let pitch = (pitch_nm / dbu_nm).round() as i64;
        let radius = metasurface_diameter_um / 2.0 * 1000.0 / dbu_nm;
        let half = (radius / pitch as f64).floor() as i64 + 2;
        let grid = SiteGrid::new(pitch, half);
        let placed = place(
            &h,
            &shapes,
            &grid,
            &PlaceLimits {
                lattice_tol_dbu: opts.lattice_tol_nm / dbu_nm,
                max_irregular: opts.max_irregular,
                max_other: opts.max_other_polygons,
            },
            &opts.walk,
        );
        let irregular = placed.irregular.len() as u64 + placed.irregular_overflow;
        Ok(GdsPosts {
            grid,
            shape_post,
            pitch_um: pdk.library.cell.pitch_um,
            posts: placed.posts,
            irregular,
            file: path.display().to_string(),
            library_posts: pdk.library.posts.len(),
        })
    }
}

impl PostSource for GdsPosts {
    fn pitch_um(&self) -> f64 {
        self.pitch_um
    }
    fn post_count(&self) -> usize {
        self.library_posts
    }
    fn describe(&self) -> String {
        format!(
            "GDS {} ({} posts on lattice sites, {} off-lattice posts left out)",
            self.file,
            self.posts - self.irregular.min(self.posts),
            self.irregular
        )
    }
    fn fill(&self, i0: i64, j0: i64, n: usize, out: &mut [u8]) -> Result<()> {
        out.par_chunks_mut(n).enumerate().for_each(|(j, row)| {
            for (i, v) in row.iter_mut().enumerate() {
                let code = self.grid.get(i0 + i as i64, j0 + j as i64);
                *v = if code == 0 {
                    NO_POST
                } else {
                    self.shape_post[decode(code).0 as usize]
                };
            }
        });
        Ok(())
    }
}
