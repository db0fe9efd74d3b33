//! Options of the verification stage, every one with a default: tolerances of the rules, the
//! neighbour search, report resolutions and the reader's limits.

use crate::mask::MaskOptions;

/// How neighbouring posts are found for the gap rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NeighbourSearch {
    /// The lattice: each site against the sites that can hold a post within the gap (complete
    /// because every lattice post lies exactly on its site; off-lattice posts are checked
    /// against an R-tree and a site window).
    Lattice,
    /// An R-tree of every post's bounding box (reference method, memory grows with posts).
    RTree,
}

/// Verification options.
#[derive(Debug, Clone)]
pub struct VerifyOptions {
    /// Reading the metasurface mask onto the lattice (tolerances and the reader's bounds).
    pub mask: MaskOptions,
    /// A vertex is on the database grid when within this of an integer (dbu).
    pub grid_tol_dbu: f64,
    /// Aperture: allowed error of the clear disc's diameter (um).
    pub aperture_diameter_tol_um: f64,
    /// Aperture: allowed offset of the clear disc's centre from the lens axis (um).
    pub aperture_centre_tol_um: f64,
    /// Marks: allowed offset between a front mark and its mirrored back mark (um).
    pub mark_tol_um: f64,
    /// Mark polygons closer than this belong to one mark (um).
    pub mark_cluster_um: f64,
    /// Neighbour search for the gap rule.
    pub neighbour: NeighbourSearch,
    /// Most exact polygon distances the gap rule measures for off-lattice posts (each costs
    /// the product of the two vertex counts): past it the remaining off-lattice posts are
    /// counted in `gap_not_checked`, and their `min_gap`/`overlap` counts are lower bounds. A
    /// carpet of stacked posts would otherwise cost the square of its density.
    pub max_irregular_pairs: u64,
    /// Examples kept per rule.
    pub max_examples: usize,
    /// Rays cast to find the aperture's clear disc.
    pub aperture_rays: usize,
    /// Phase-error map size (pixels per side).
    pub map_pixels: usize,
    /// Histogram bins over [-pi, pi].
    pub histogram_bins: usize,
    /// Radial bins of the profiles.
    pub radial_bins: usize,
    /// Sampling of the stray-light trace through the aperture face's clear areas.
    pub stray: crate::straylight::StrayOptions,
}

impl Default for VerifyOptions {
    fn default() -> Self {
        VerifyOptions {
            mask: MaskOptions::default(),
            grid_tol_dbu: 1e-6,
            aperture_diameter_tol_um: 0.2,
            aperture_centre_tol_um: 0.5,
            mark_tol_um: 0.5,
            mark_cluster_um: 25.0,
            neighbour: NeighbourSearch::Lattice,
            max_irregular_pairs: 200_000,
            max_examples: 10,
            aperture_rays: 720,
            map_pixels: 400,
            histogram_bins: 72,
            radial_bins: 80,
            stray: crate::straylight::StrayOptions::default(),
        }
    }
}
