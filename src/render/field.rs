//! Between the simulated field angles: the image-height curve r(theta) of the chief ray
//! (monotone cubic through the bank's points, Fritsch and Carlson 1980, so its inverse and its
//! derivative exist everywhere) and the PSF at any field angle by registered interpolation:
//! both neighbouring PSFs shifted to their chief-ray image points, blended linearly in theta,
//! and placed at the interpolated chief-ray point. At a simulated angle the blend is that PSF.

use super::bank::BankPsf;

/// r(theta) of one wavelength: knots at the bank's fields.
#[derive(Debug, Clone)]
pub struct HeightCurve {
    theta: Vec<f64>,
    r: Vec<f64>,
    slope: Vec<f64>,
}

impl HeightCurve {
    /// [`HeightCurve::new`], or the one-line error naming the bank's `mtf.json` in `dir`.
    pub fn of_bank_row(row: &[BankPsf], dir: &std::path::Path) -> crate::error::Result<Self> {
        Self::new(row).ok_or_else(|| {
            crate::error::Error::input(
                dir.join("mtf.json"),
                "predicted_image_um",
                "chief-ray heights must rise strictly with the field angle (at least two fields)",
            )
        })
    }

    /// From one wavelength's row of the bank (fields ascending). `None` if the chief-ray
    /// heights do not rise strictly with the field (no inverse: the bank cannot place a scene).
    pub fn new(row: &[BankPsf]) -> Option<Self> {
        let theta: Vec<f64> = row.iter().map(|p| p.field_deg.to_radians()).collect();
        let r: Vec<f64> = row.iter().map(|p| p.chief_um).collect();
        let n = theta.len();
        if n < 2 || r.windows(2).any(|w| w[1] <= w[0]) {
            return None;
        }
        let sec: Vec<f64> = (0..n - 1)
            .map(|i| (r[i + 1] - r[i]) / (theta[i + 1] - theta[i]))
            .collect();
        let mut slope = vec![0.0; n];
        slope[0] = sec[0];
        slope[n - 1] = sec[n - 2];
        for i in 1..n - 1 {
            // Fritsch-Carlson: weighted harmonic mean of the neighbouring secants.
            let (h0, h1) = (theta[i] - theta[i - 1], theta[i + 1] - theta[i]);
            let (w0, w1) = (2.0 * h1 + h0, h1 + 2.0 * h0);
            slope[i] = (w0 + w1) / (w0 / sec[i - 1] + w1 / sec[i]);
        }
        Some(HeightCurve { theta, r, slope })
    }

    /// Largest field angle (rad).
    pub fn theta_max(&self) -> f64 {
        *self.theta.last().expect("two knots")
    }

    fn segment(&self, t: f64) -> usize {
        self.theta
            .partition_point(|&x| x <= t)
            .saturating_sub(1)
            .min(self.theta.len() - 2)
    }

    /// r(theta) (um) and dr/dtheta (um/rad), theta in rad within [0, theta_max].
    pub fn eval(&self, t: f64) -> (f64, f64) {
        self.eval_in(self.segment(t), t)
    }

    /// [`HeightCurve::eval`] on segment `i` (the cubic of knots i and i + 1).
    fn eval_in(&self, i: usize, t: f64) -> (f64, f64) {
        let h = self.theta[i + 1] - self.theta[i];
        let s = (t - self.theta[i]) / h;
        let (p0, p1, m0, m1) = (
            self.r[i],
            self.r[i + 1],
            self.slope[i] * h,
            self.slope[i + 1] * h,
        );
        let (s2, s3) = (s * s, s * s * s);
        let r = (2.0 * s3 - 3.0 * s2 + 1.0) * p0
            + (s3 - 2.0 * s2 + s) * m0
            + (-2.0 * s3 + 3.0 * s2) * p1
            + (s3 - s2) * m1;
        let dr = ((6.0 * s2 - 6.0 * s) * p0
            + (3.0 * s2 - 4.0 * s + 1.0) * m0
            + (-6.0 * s2 + 6.0 * s) * p1
            + (3.0 * s2 - 2.0 * s) * m1)
            / h;
        (r, dr)
    }

    /// theta (rad) whose chief ray lands at radius `r_um`; `None` beyond the last field.
    pub fn inverse(&self, r_um: f64) -> Option<f64> {
        if r_um.is_nan() || r_um < self.r[0] || r_um > *self.r.last().expect("two knots") {
            return None;
        }
        let i = self
            .r
            .partition_point(|&x| x <= r_um)
            .saturating_sub(1)
            .min(self.r.len() - 2);
        // Newton on the segment's cubic, kept inside a bracket that every step narrows
        // (bisection where Newton would leave it): the same root as 60 halvings, in a few
        // evaluations.
        let (mut lo, mut hi) = (self.theta[i], self.theta[i + 1]);
        let (r0, r1) = (self.r[i], self.r[i + 1]);
        let mut t = if r1 > r0 {
            lo + (hi - lo) * (r_um - r0) / (r1 - r0)
        } else {
            0.5 * (lo + hi)
        };
        for _ in 0..100 {
            let (r, dr) = self.eval_in(i, t);
            let f = r - r_um;
            if f == 0.0 {
                return Some(t);
            }
            if f < 0.0 {
                lo = t;
            } else {
                hi = t;
            }
            let next = if dr > 0.0 { t - f / dr } else { f64::NAN };
            let next = if next > lo && next < hi {
                next
            } else {
                0.5 * (lo + hi)
            };
            if (next - t).abs() <= 1e-15 * t.abs().max(1e-3) || hi - lo <= 1e-15 * hi.abs() {
                return Some(next);
            }
            t = next;
        }
        Some(t)
    }

    /// Solid angle per unit image area at theta (sr/um^2): sin(theta) / (r dr/dtheta), and
    /// 1 / (dr/dtheta)^2 on the axis.
    pub fn solid_angle_per_area(&self, t: f64) -> f64 {
        let (r, dr) = self.eval(t);
        if r < 1e-9 {
            1.0 / (dr * dr)
        } else {
            t.sin() / (r * dr)
        }
    }
}

/// The PSF at a field angle between two simulated ones, in registered coordinates (relative
/// to its chief-ray point, x outward along the radius).
#[derive(Debug, Clone, Copy)]
pub struct FieldPsf<'a> {
    pub a: &'a BankPsf,
    pub b: &'a BankPsf,
    /// Weight of `b`.
    pub t: f64,
}

impl<'a> FieldPsf<'a> {
    /// The blend at `theta_deg` from one wavelength's row (fields ascending); `None` beyond
    /// the last simulated field.
    pub fn new(row: &'a [BankPsf], theta_deg: f64) -> Option<Self> {
        let last = row.last()?;
        if theta_deg.is_nan() || theta_deg < 0.0 || theta_deg > last.field_deg + 1e-9 {
            return None;
        }
        let i = row
            .partition_point(|p| p.field_deg <= theta_deg)
            .saturating_sub(1)
            .min(row.len().saturating_sub(2));
        if row.len() == 1 {
            return Some(FieldPsf {
                a: &row[0],
                b: &row[0],
                t: 0.0,
            });
        }
        let (a, b) = (&row[i], &row[i + 1]);
        let t = ((theta_deg - a.field_deg) / (b.field_deg - a.field_deg)).clamp(0.0, 1.0);
        Some(FieldPsf { a, b, t })
    }

    /// Index of `a` in the row it came from.
    pub fn index_a(&self, row: &[BankPsf]) -> usize {
        row.iter()
            .position(|p| std::ptr::eq(p, self.a))
            .expect("from row")
    }

    /// Index of `b` in the row it came from.
    pub fn index_b(&self, row: &[BankPsf]) -> usize {
        row.iter()
            .position(|p| std::ptr::eq(p, self.b))
            .expect("from row")
    }

    /// Intensity at `(u, v)` um from the chief-ray point (u outward, v sagittal).
    #[inline]
    pub fn at(&self, u: f64, v: f64) -> f64 {
        if self.t == 0.0 {
            self.a.at(u, v)
        } else if self.t == 1.0 {
            self.b.at(u, v)
        } else {
            (1.0 - self.t) * self.a.at(u, v) + self.t * self.b.at(u, v)
        }
    }

    /// Half-width (um) of the registered window (the smaller of the two).
    pub fn half_width_um(&self) -> f64 {
        let h = |p: &BankPsf| (p.m / 2) as f64 * p.pitch_um - (p.chief_um - p.centre_um).abs();
        h(self.a).min(h(self.b))
    }
}
