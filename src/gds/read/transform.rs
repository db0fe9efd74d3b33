//! GDS placement transforms: reflection about x, then magnification, then rotation
//! (counter-clockwise), then translation. Kept exact (integer matrix, integer translation) when
//! the angle is a multiple of 90 degrees and the magnification an integer, so that the 8
//! lattice symmetries compose without rounding; otherwise a general affine map in f64, whose
//! images of integer vertices may fall off the database grid.

use super::Strans;

/// An affine map `p -> M p + t` in database units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Transform {
    /// Integer matrix `[a, b, c, d]` (row-major) and integer translation.
    Exact { m: [i64; 4], t: [i64; 2] },
    /// General matrix and translation.
    General { m: [f64; 4], t: [f64; 2] },
}

/// The 8 symmetries of the square as row-major matrices; index = orientation code.
pub const D4: [[i64; 4]; 8] = [
    [1, 0, 0, 1],
    [0, -1, 1, 0],
    [-1, 0, 0, -1],
    [0, 1, -1, 0],
    [1, 0, 0, -1],
    [0, 1, 1, 0],
    [-1, 0, 0, 1],
    [0, -1, -1, 0],
];

impl Transform {
    pub const IDENTITY: Transform = Transform::Exact {
        m: [1, 0, 0, 1],
        t: [0, 0],
    };

    /// The transform of a reference's STRANS placed at `origin`.
    pub fn from_strans(s: &Strans, origin: (f64, f64)) -> Transform {
        let q = s.angle_deg / 90.0;
        let qr = q.round();
        let mr = s.mag.round();
        let exact_lin = (q - qr).abs() < 1e-12
            && (s.mag - mr).abs() < 1e-12
            && mr >= 1.0
            && origin.0.fract() == 0.0
            && origin.1.fract() == 0.0;
        let fy = if s.reflect_x { -1.0 } else { 1.0 };
        if exact_lin {
            let k = (qr as i64).rem_euclid(4);
            let (c, sn) = [(1, 0), (0, 1), (-1, 0), (0, -1)][k as usize];
            let mg = mr as i64;
            let f = if s.reflect_x { -1 } else { 1 };
            // R * S * F: [c -s; s c] * mag * [1 0; 0 f]
            Transform::Exact {
                m: [c * mg, -sn * mg * f, sn * mg, c * mg * f],
                t: [origin.0 as i64, origin.1 as i64],
            }
        } else {
            let a = s.angle_deg.to_radians();
            let (c, sn) = (a.cos(), a.sin());
            let mg = s.mag;
            Transform::General {
                m: [c * mg, -sn * mg * fy, sn * mg, c * mg * fy],
                t: [origin.0, origin.1],
            }
        }
    }

    /// Matrix and translation as f64.
    pub fn as_f64(&self) -> ([f64; 4], [f64; 2]) {
        match *self {
            Transform::Exact { m, t } => (
                [m[0] as f64, m[1] as f64, m[2] as f64, m[3] as f64],
                [t[0] as f64, t[1] as f64],
            ),
            Transform::General { m, t } => (m, t),
        }
    }

    /// `self ∘ inner` (apply `inner` first).
    pub fn then_inner(&self, inner: &Transform) -> Transform {
        match (self, inner) {
            (Transform::Exact { m: a, t: ta }, Transform::Exact { m: b, t: tb }) => {
                // In i128 so that no product can overflow; kept exact only within 2^40.
                let (a, ta, b, tb) = (
                    a.map(i128::from),
                    ta.map(i128::from),
                    b.map(i128::from),
                    tb.map(i128::from),
                );
                let m = [
                    a[0] * b[0] + a[1] * b[2],
                    a[0] * b[1] + a[1] * b[3],
                    a[2] * b[0] + a[3] * b[2],
                    a[2] * b[1] + a[3] * b[3],
                ];
                let t = [
                    a[0] * tb[0] + a[1] * tb[1] + ta[0],
                    a[2] * tb[0] + a[3] * tb[1] + ta[1],
                ];
                if m.iter().chain(t.iter()).all(|v| v.abs() < (1 << 40)) {
                    Transform::Exact {
                        m: m.map(|v| v as i64),
                        t: t.map(|v| v as i64),
                    }
                } else {
                    Self::general_compose(self, inner)
                }
            }
            _ => Self::general_compose(self, inner),
        }
    }

    fn general_compose(outer: &Transform, inner: &Transform) -> Transform {
        let (a, ta) = outer.as_f64();
        let (b, tb) = inner.as_f64();
        Transform::General {
            m: [
                a[0] * b[0] + a[1] * b[2],
                a[0] * b[1] + a[1] * b[3],
                a[2] * b[0] + a[3] * b[2],
                a[2] * b[1] + a[3] * b[3],
            ],
            t: [
                a[0] * tb[0] + a[1] * tb[1] + ta[0],
                a[2] * tb[0] + a[3] * tb[1] + ta[1],
            ],
        }
    }

    /// Translate by an exact integer offset after `self`.
    pub fn translated(&self, dx: i64, dy: i64) -> Transform {
        match *self {
            Transform::Exact { m, t } => match (t[0].checked_add(dx), t[1].checked_add(dy)) {
                (Some(x), Some(y)) if x.abs() < (1 << 40) && y.abs() < (1 << 40) => {
                    Transform::Exact { m, t: [x, y] }
                }
                _ => Transform::General {
                    m: m.map(|v| v as f64),
                    t: [t[0] as f64 + dx as f64, t[1] as f64 + dy as f64],
                },
            },
            Transform::General { m, t } => Transform::General {
                m,
                t: [t[0] + dx as f64, t[1] + dy as f64],
            },
        }
    }

    /// Apply to a point (f64).
    pub fn apply(&self, p: (f64, f64)) -> (f64, f64) {
        let (m, t) = self.as_f64();
        (
            m[0] * p.0 + m[1] * p.1 + t[0],
            m[2] * p.0 + m[3] * p.1 + t[1],
        )
    }

    /// Apply to an integer point exactly when the transform is exact.
    pub fn apply_i(&self, p: (i32, i32)) -> Option<(i64, i64)> {
        match *self {
            Transform::Exact { m, t } => {
                let (x, y) = (p.0 as i128, p.1 as i128);
                let m = m.map(i128::from);
                let rx = m[0] * x + m[1] * y + t[0] as i128;
                let ry = m[2] * x + m[3] * y + t[1] as i128;
                Some((i64::try_from(rx).ok()?, i64::try_from(ry).ok()?))
            }
            Transform::General { .. } => None,
        }
    }

    /// The D4 orientation code (0..8) when exact with unit magnification.
    pub fn orient(&self) -> Option<u8> {
        match self {
            Transform::Exact { m, .. } => D4.iter().position(|d| d == m).map(|i| i as u8),
            Transform::General { .. } => None,
        }
    }

    /// Integer translation when exact.
    pub fn offset_i(&self) -> Option<(i64, i64)> {
        match *self {
            Transform::Exact { t, .. } => Some((t[0], t[1])),
            Transform::General { .. } => None,
        }
    }

    /// Linear scale factor (sqrt |det|).
    pub fn scale(&self) -> f64 {
        let (m, _) = self.as_f64();
        (m[0] * m[3] - m[1] * m[2]).abs().sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gds_order_reflect_then_rotate() {
        // Reflect about x then rotate 90: (1, 2) -> (1, -2) -> (2, 1).
        let s = Strans {
            reflect_x: true,
            mag: 1.0,
            angle_deg: 90.0,
        };
        let t = Transform::from_strans(&s, (10.0, 20.0));
        assert_eq!(t.apply_i((1, 2)), Some((12, 21)));
        assert!(t.orient().is_some());
        let g = Transform::from_strans(
            &Strans {
                reflect_x: true,
                mag: 1.0,
                angle_deg: 90.0 + 1e-9,
            },
            (10.0, 20.0),
        );
        let p = g.apply((1.0, 2.0));
        assert!((p.0 - 12.0).abs() < 1e-6 && (p.1 - 21.0).abs() < 1e-6);
        // mag 2, rotate 180
        let m = Transform::from_strans(
            &Strans {
                reflect_x: false,
                mag: 2.0,
                angle_deg: 180.0,
            },
            (0.0, 0.0),
        );
        assert_eq!(m.apply_i((1, 2)), Some((-2, -4)));
        assert_eq!(m.orient(), None);
    }

    #[test]
    fn all_d4_compose_in_group() {
        for a in D4 {
            for b in D4 {
                let c = Transform::Exact { m: a, t: [0, 0] }
                    .then_inner(&Transform::Exact { m: b, t: [0, 0] });
                assert!(c.orient().is_some());
            }
        }
    }
}
