//! A metasurface mask read back onto the lattice: the file read with the bounded reader, its
//! database unit checked against the PDK's, its hierarchy walked once (no flattening), every
//! distinct post shape matched to the library, and every post placed on the site grid
//! ([`read_posts`]); verify checks the rules on the result, backsim simulates it through
//! [`MaskPosts`]. Off-lattice ("irregular") posts are kept apart and counted.

use super::post_source::{PostSource, NO_POST};
use super::shapes::{Match, ShapeTable};
use super::sites::{decode, place, PlaceLimits, Placed, SiteGrid};
use crate::error::{Error, Result};
use crate::gds::read::{gds_error, GdsLibrary, Hierarchy, ReadLimits, WalkLimits};
use crate::pdk::Pdk;
use std::path::Path;
use std::time::Instant;

/// How a mask is read onto the lattice, every bound with a default.
#[derive(Debug, Clone)]
pub struct MaskOptions {
    /// A post matches a library post when its area-equivalent diameter is within this (nm).
    pub library_match_tol_nm: f64,
    /// A post is on its site when its centroid is within this distance (nm).
    pub lattice_tol_nm: f64,
    /// Most off-lattice/irregular posts kept individually (beyond: counted only).
    pub max_irregular: usize,
    /// Most lattice sites of the dense site grid ((2 R / p + 5)^2, 4 bytes each).
    pub max_sites: u64,
    /// Most non-post polygons (marks, keep-outs, outline, labels) kept.
    pub max_other_polygons: usize,
    /// Most vertices of the kept non-post polygons, all together (16 bytes each).
    pub max_other_vertices: u64,
    /// Most non-post polygons a file may place (counted before the walk; a mask's marks and
    /// outline are a few hundred, so a file beyond this is refused rather than walked).
    pub max_other_placed: u64,
    /// Reader limits.
    pub read: ReadLimits,
    /// Walk limits.
    pub walk: WalkLimits,
}

impl Default for MaskOptions {
    fn default() -> Self {
        MaskOptions {
            library_match_tol_nm: 3.0,
            lattice_tol_nm: 1.0,
            max_irregular: 1_000_000,
            max_sites: 400_000_000,
            max_other_polygons: 100_000,
            max_other_vertices: 4_000_000,
            max_other_placed: 10_000_000,
            read: ReadLimits::default(),
            walk: WalkLimits::default(),
        }
    }
}

impl MaskOptions {
    /// The placement's caps.
    pub fn place_limits(&self, dbu_nm: f64) -> PlaceLimits {
        PlaceLimits {
            lattice_tol_dbu: self.lattice_tol_nm / dbu_nm,
            max_irregular: self.max_irregular,
            max_other: self.max_other_polygons,
            max_other_vertices: self.max_other_vertices,
        }
    }
}

/// Refuse a file that places more non-post polygons than [`MaskOptions::max_other_placed`].
pub fn check_other_count(path: &Path, placed: u64, opts: &MaskOptions) -> Result<()> {
    if placed > opts.max_other_placed {
        return Err(Error::input(
            path,
            "polygons",
            format!(
                "the file places {placed} polygons that are not posts, more than the limit of {} (MaskOptions::max_other_placed; marks, outline and labels are a few hundred)",
                opts.max_other_placed
            ),
        ));
    }
    Ok(())
}

/// Read a mask file and check its database unit against the PDK's.
pub fn read_mask(path: &Path, limits: &ReadLimits, dbu_nm: f64) -> Result<GdsLibrary> {
    let lib = GdsLibrary::read(path, limits)?;
    if (lib.dbu_nm() - dbu_nm).abs() > 1e-9 * dbu_nm {
        return Err(Error::input(
            path,
            "UNITS",
            format!(
                "masks do not match the PDK: database unit {} nm vs the PDK's dbu_nm = {dbu_nm}",
                lib.dbu_nm()
            ),
        ));
    }
    Ok(lib)
}

/// The lattice pitch of a PDK in database units (a whole number, or an error naming the rule).
pub fn pitch_dbu(pdk: &Pdk) -> Result<i64> {
    let dbu_nm = pdk.rules.dbu_nm as f64;
    let pitch_nm = pdk.library.cell.pitch_um * 1000.0;
    let pitch = (pitch_nm / dbu_nm).round() as i64;
    if ((pitch as f64) * dbu_nm - pitch_nm).abs() > 1e-6 || pitch <= 0 {
        return Err(Error::input(
            pdk.dir.join("rules.toml"),
            "dbu_nm",
            format!("the lattice pitch {pitch_nm} nm is not a whole number of database units"),
        ));
    }
    Ok(pitch)
}

/// A mask placed on the lattice.
pub struct ReadPosts {
    /// The file as read.
    pub lib: GdsLibrary,
    /// Distinct post shapes and their library match.
    pub shapes: ShapeTable,
    /// The site grid, filled.
    pub grid: SiteGrid,
    /// Counts, irregular posts and other layers' polygons.
    pub placed: Placed,
    /// Seconds reading and placing.
    pub read_s: f64,
    pub place_s: f64,
}

/// Read `path` and place every post on the lattice of a metasurface of the given diameter.
pub fn read_posts(
    path: &Path,
    pdk: &Pdk,
    metasurface_diameter_um: f64,
    opts: &MaskOptions,
) -> Result<ReadPosts> {
    let t0 = Instant::now();
    let lib = read_mask(path, &opts.read, pdk.rules.dbu_nm as f64)?;
    let read_s = t0.elapsed().as_secs_f64();
    let mut r = place_posts(lib, path, pdk, metasurface_diameter_um, opts)?;
    r.read_s += read_s;
    Ok(r)
}

/// Place every post of a parsed mask (`path` names it in messages) on the lattice: the
/// hierarchy checked, the post and other-layer counts bounded before the walk, one walk.
pub fn place_posts(
    lib: GdsLibrary,
    path: &Path,
    pdk: &Pdk,
    metasurface_diameter_um: f64,
    opts: &MaskOptions,
) -> Result<ReadPosts> {
    let t0 = Instant::now();
    let dbu_nm = pdk.rules.dbu_nm as f64;
    let pitch = pitch_dbu(pdk)?;
    let h = Hierarchy::new(&lib, None, &opts.walk).map_err(|e| gds_error(path, e))?;
    let read_s = t0.elapsed().as_secs_f64();
    let t = Instant::now();
    let l = pdk.rules.layer("posts")?;
    let shapes = ShapeTable::build(
        &lib,
        (l.layer, l.datatype),
        &pdk.drawn_diameters_nm(),
        pdk.rules.post_vertices as usize,
        opts.library_match_tol_nm,
        dbu_nm,
        pitch,
        opts.lattice_tol_nm / dbu_nm,
    );
    let radius = metasurface_diameter_um / 2.0 * 1000.0 / dbu_nm;
    let half = (radius / pitch as f64).floor() as i64 + 2;
    let sites = ((2 * half + 1) as u64).pow(2);
    if sites > opts.max_sites {
        return Err(Error::input(
            path,
            "metasurface",
            format!(
                "{sites} lattice sites exceed the limit of {} (MaskOptions::max_sites)",
                opts.max_sites
            ),
        ));
    }
    // Counted over the cells before anything is placed: the walk's time is bounded by what
    // the lattice can hold, not by what a file asks for.
    let post_count = |c: usize| {
        shapes.shape_of[c]
            .iter()
            .filter(|&&s| s != u32::MAX)
            .count()
    };
    let flat_posts = h.flat_count(|c| post_count(c) as u64);
    let flat_other = h.flat_count(|c| (lib.cells[c].polygons.len() - post_count(c)) as u64);
    let most_posts = sites.saturating_add(opts.max_irregular as u64);
    if flat_posts > most_posts {
        return Err(Error::input(
            path,
            "posts",
            format!(
                "the file places {flat_posts} posts, more than its {sites} lattice sites (one post each) plus {} off-lattice posts (MaskOptions::max_irregular): posts are stacked or the mask is not this recipe's",
                opts.max_irregular
            ),
        ));
    }
    check_other_count(path, flat_other, opts)?;
    let grid = SiteGrid::new(pitch, half);
    let placed = place(&h, &shapes, &grid, &opts.place_limits(dbu_nm), &opts.walk);
    drop(h);
    Ok(ReadPosts {
        lib,
        shapes,
        grid,
        placed,
        read_s,
        place_s: t.elapsed().as_secs_f64(),
    })
}

/// The posts of a mask as written, as a [`PostSource`]: each site's shape matched to its
/// library post. A shape that matches no library post is a one-line error ("masks do not match
/// the PDK"), and so are posts off the lattice (with their count): a source that silently left
/// them out would simulate another lens.
pub struct MaskPosts {
    grid: SiteGrid,
    /// Library post of each shape id.
    shape_post: Vec<u8>,
    pitch_um: f64,
    posts: u64,
    file: String,
    library_posts: usize,
}

impl MaskPosts {
    /// Read `path` against `pdk`.
    pub fn read(path: &Path, pdk: &Pdk, metasurface_diameter_um: f64) -> Result<Self> {
        let r = read_posts(path, pdk, metasurface_diameter_um, &MaskOptions::default())?;
        let mut shape_post = Vec::with_capacity(r.shapes.shapes.len());
        for s in &r.shapes.shapes {
            match &s.matched {
                Match::Post(k, _) => shape_post.push(*k as u8),
                Match::None(why) => {
                    return Err(Error::input(
                        path,
                        format!("cell `{}`", r.lib.cells[s.cell].name),
                        format!(
                            "masks do not match the PDK library `{}`: {why}",
                            pdk.library.material
                        ),
                    ))
                }
            }
        }
        let irregular = r.placed.irregular.len() as u64 + r.placed.irregular_overflow;
        if irregular > 0 {
            return Err(Error::input(
                path,
                "posts",
                format!(
                    "{irregular} of {} posts are off the lattice (not at a site under a lattice symmetry); the back-simulation samples lattice sites only (`metafab verify` lists where they are)",
                    r.placed.posts
                ),
            ));
        }
        Ok(MaskPosts {
            grid: r.grid,
            shape_post,
            pitch_um: pdk.library.cell.pitch_um,
            posts: r.placed.posts,
            file: path.display().to_string(),
            library_posts: pdk.library.posts.len(),
        })
    }
}

impl PostSource for MaskPosts {
    fn pitch_um(&self) -> f64 {
        self.pitch_um
    }
    fn post_count(&self) -> usize {
        self.library_posts
    }
    fn describe(&self) -> String {
        format!("GDS {} ({} posts on lattice sites)", self.file, self.posts)
    }
    fn post_at(&self, i: i64, j: i64) -> u8 {
        match self.grid.get(i, j) {
            0 => NO_POST,
            code => self.shape_post[decode(code).0 as usize],
        }
    }
}

/// Every placed polygon of a file with no posts in it (the aperture face), with the count
/// left out past the caps of `opts` (`max_other_polygons`, `max_other_vertices`).
pub fn all_polygons(h: &Hierarchy, opts: &MaskOptions) -> (Vec<super::sites::OtherPoly>, u64) {
    let shapes = ShapeTable {
        shapes: Vec::new(),
        shape_of: h
            .lib
            .cells
            .iter()
            .map(|c| vec![u32::MAX; c.polygons.len()])
            .collect(),
        anchor_of: h
            .lib
            .cells
            .iter()
            .map(|c| vec![(0, 0); c.polygons.len()])
            .collect(),
        max_reach: 0.0,
    };
    let placed = place(
        h,
        &shapes,
        &SiteGrid::new(1, 0),
        &PlaceLimits {
            max_irregular: 0,
            ..opts.place_limits(1.0)
        },
        &opts.walk,
    );
    (placed.others, placed.others_overflow)
}
