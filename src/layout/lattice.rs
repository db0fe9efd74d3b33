//! The centred square lattice of post sites (i p, j p) inside the metasurface disc, and its
//! eight-fold symmetry. Inclusion rule: a site is patterned when its centre lies inside the
//! metasurface radius, (i p)^2 + (j p)^2 <= R^2, tested exactly in integer database units.
//! Symmetry parts: the centre site, the axis (j = 0, i > 0, placed 4 times), the diagonal
//! (i = j > 0, 4 times) and the open octant (0 < j < i, 8 times); together they cover every
//! site exactly once.

use super::design_input::DesignInput;
use crate::gds::Orient;
use super::lookup::LookupPlan;
use crate::design::EvenPhase;

/// Lattice geometry in database units.
#[derive(Debug, Clone, Copy)]
pub struct Lattice {
    pub pitch_dbu: i64,
    pub radius_dbu: i64,
}

/// Integer square root (floor).
pub fn isqrt(v: i64) -> i64 {
    if v <= 0 {
        return 0;
    }
    let mut x = (v as f64).sqrt() as i64;
    while x * x > v {
        x -= 1;
    }
    while (x + 1) * (x + 1) <= v {
        x += 1;
    }
    x
}

impl Lattice {
    /// Whether site (i, j) is patterned.
    pub fn contains(&self, i: i64, j: i64) -> bool {
        let p = self.pitch_dbu;
        (i * p) * (i * p) + (j * p) * (j * p) <= self.radius_dbu * self.radius_dbu
    }

    /// Largest |i| of a patterned site.
    pub fn imax(&self) -> i64 {
        self.radius_dbu / self.pitch_dbu
    }

    /// Largest j >= 0 with (i, j) patterned, or `None` if the column i has no site.
    pub fn jmax(&self, i: i64) -> Option<i64> {
        let p = self.pitch_dbu;
        let rest = self.radius_dbu * self.radius_dbu - (i * p) * (i * p);
        (rest >= 0).then(|| isqrt(rest / (p * p)))
    }

    /// The open-octant sites of column i: j in 1..=octant_jend(i) (empty when < 1).
    pub fn octant_jend(&self, i: i64) -> i64 {
        self.jmax(i).map_or(0, |j| j.min(i - 1))
    }

    /// Largest i with the diagonal site (i, i) patterned.
    pub fn diag_max(&self) -> i64 {
        let p = self.pitch_dbu;
        isqrt(self.radius_dbu * self.radius_dbu / (2 * p * p))
    }

    /// Number of patterned sites.
    pub fn count(&self) -> u64 {
        (-self.imax()..=self.imax())
            .map(|i| self.jmax(i).map_or(0, |j| 2 * j as u64 + 1))
            .sum()
    }
}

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
    pub design: &'a DesignInput,
    pub pitch_um: f64,
    /// Phase centre (um) relative to the lattice origin.
    pub centre_um: [f64; 2],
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
        let bin = if self.plan.angle_step_deg.is_some() {
            self.plan.angle_bin(self.design.mean_angle_deg(r2.sqrt()))
        } else {
            0
        };
        self.plan.choose(w, bin)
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

    #[test]
    fn reference_lens_site_count() {
        // BRIEF: 38,484,321 posts on the 1.54 mm lens at 220 nm pitch.
        let l = Lattice {
            pitch_dbu: 220,
            radius_dbu: 770_000,
        };
        assert_eq!(l.count(), 38_484_321);
    }
}
