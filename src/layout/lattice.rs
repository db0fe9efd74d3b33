//! The lattice's eight-fold symmetry as the layout writes it, and the post chosen at each site
//! (the lookup of the design phase, [`SiteChooser`], a [`PostSource`]). The lattice itself is
//! [`crate::mask::Lattice`]. Symmetry parts: the centre site, the axis (j = 0, i > 0, placed 4 times), the diagonal
//! (i = j > 0, 4 times) and the open octant (0 < j < i, 8 times); together they cover every
//! site exactly once.

use super::lookup::LookupPlan;
use crate::design::DesignFile;
use crate::design::EvenPhase;
use crate::gds::Orient;
use crate::mask::{Lattice, PostSource, NO_POST};

/// The eight placements of the octant cell (images of 0 < y < x).
pub const OCTANT_ORIENTS: [Orient; 8] = [
    Orient {
        reflect_x: false,
        quarter_turns: 0,
    },
    Orient {
        reflect_x: true,
        quarter_turns: 1,
    },
    Orient {
        reflect_x: false,
        quarter_turns: 1,
    },
    Orient {
        reflect_x: true,
        quarter_turns: 2,
    },
    Orient {
        reflect_x: false,
        quarter_turns: 2,
    },
    Orient {
        reflect_x: true,
        quarter_turns: 3,
    },
    Orient {
        reflect_x: false,
        quarter_turns: 3,
    },
    Orient {
        reflect_x: true,
        quarter_turns: 0,
    },
];

/// The four placements of the axis and diagonal cells (quarter turns).
pub const QUARTER_ORIENTS: [Orient; 4] = [
    Orient {
        reflect_x: false,
        quarter_turns: 0,
    },
    Orient {
        reflect_x: false,
        quarter_turns: 1,
    },
    Orient {
        reflect_x: false,
        quarter_turns: 2,
    },
    Orient {
        reflect_x: false,
        quarter_turns: 3,
    },
];

/// Post choice per site: the phase evaluated at the site, wrapped, looked up.
#[derive(Debug, Clone)]
pub struct SiteChooser<'a> {
    pub plan: &'a LookupPlan,
    pub phase: &'a EvenPhase,
    pub design: &'a DesignFile,
    pub pitch_um: f64,
    /// Phase centre (um) relative to the lattice origin.
    pub centre_um: [f64; 2],
    /// The patterned sites.
    pub lattice: Lattice,
    /// Posts in the library.
    pub posts: usize,
}

impl SiteChooser<'_> {
    /// The post at site (i, j). With a centred phase, r^2 is computed from the integer
    /// i^2 + j^2, so symmetric sites get bit-identical phases and the same post.
    #[inline]
    pub fn choose(&self, i: i64, j: i64) -> u8 {
        let r2 = if self.centre_um == [0.0, 0.0] {
            (i * i + j * j) as f64 * (self.pitch_um * self.pitch_um)
        } else {
            let x = i as f64 * self.pitch_um - self.centre_um[0];
            let y = j as f64 * self.pitch_um - self.centre_um[1];
            x * x + y * y
        };
        let w = self.phase.phase_r2(r2).rem_euclid(std::f64::consts::TAU);
        let r = r2.sqrt();
        let bin = self.plan.bin_at(r, || self.design.mean_angle_deg(r));
        self.plan.choose(w, bin)
    }
}

/// The posts layout writes: the lookup at every patterned site.
impl PostSource for SiteChooser<'_> {
    fn pitch_um(&self) -> f64 {
        self.pitch_um
    }
    fn post_count(&self) -> usize {
        self.posts
    }
    fn describe(&self) -> String {
        format!("layout lookup ({} posts)", self.posts)
    }
    fn post_at(&self, i: i64, j: i64) -> u8 {
        if self.lattice.contains(i, j) {
            self.choose(i, j)
        } else {
            NO_POST
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_cover_the_disc_once() {
        let l = Lattice {
            pitch_dbu: 220,
            radius_dbu: 30_000,
        };
        let mut seen = std::collections::BTreeSet::new();
        let mut add = |x: i64, y: i64| assert!(seen.insert((x, y)), "({x},{y}) twice");
        add(0, 0);
        for i in 1..=l.imax() {
            if l.contains(i, 0) {
                for o in QUARTER_ORIENTS {
                    let (x, y) = o.apply(i, 0);
                    add(x, y);
                }
            }
        }
        for i in 1..=l.diag_max() {
            for o in QUARTER_ORIENTS {
                let (x, y) = o.apply(i, i);
                add(x, y);
            }
        }
        for i in 2..=l.imax() {
            for j in 1..=l.octant_jend(i) {
                for o in OCTANT_ORIENTS {
                    let (x, y) = o.apply(i, j);
                    add(x, y);
                }
            }
        }
        assert_eq!(seen.len() as u64, l.count());
        assert!(seen.iter().all(|&(x, y)| l.contains(x, y)));
    }
}
