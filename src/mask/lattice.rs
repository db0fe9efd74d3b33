//! The centred square lattice of post sites (i p, j p) inside the metasurface disc. Inclusion
//! rule: a site is patterned when its centre lies inside the metasurface radius,
//! (i p)^2 + (j p)^2 <= R^2, tested exactly in integer database units.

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

#[cfg(test)]
mod tests {
    use super::*;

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
