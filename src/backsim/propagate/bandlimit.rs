//! The band limit of the angular-spectrum transfer function (Matsushima & Shimobaba 2009),
//! generalised to a shifted output window and to a stack of layers: a plane-wave component of
//! transverse frequency f lands, by stationary phase, at lateral distance
//! `x_G(f) = sum_j d_j f_x / sqrt(n_j^2 / lambda^2 - |f|^2)` from where it left. The sampled
//! transfer function is free of aliasing (its local frequency below the grid's Nyquist limit,
//! equivalently the convolution kernel does not wrap around the periodic window) only where
//! `|x_G - X| <= L_x` and `|y_G - Y| <= L_y`; components outside are dropped and their power is
//! counted as leaving the window. Evanescent components (|f| >= n_min / lambda) are dropped:
//! after a few wavelengths they carry no power.

use super::{Grid, Layer};

/// Where the band is cut.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BandLimit {
    /// Output-window offset X, Y (um) from the input window's centre.
    pub offset_um: [f64; 2],
    /// Largest allowed |x_G - X|, |y_G - Y| (um). With a source of half-width a and an output
    /// region of interest of half-width b in a window W, `W - a - b` keeps the region free of
    /// wrapped light; Matsushima's rule (2x padding) is W / 2.
    pub half_range_um: [f64; 2],
}

/// Lateral walk (x_G, y_G) (um) of the component (fx, fy) through `layers`, or `None` when it
/// is evanescent in one of them.
pub fn walk(layers: &[Layer], wavelength_um: f64, fx: f64, fy: f64) -> Option<[f64; 2]> {
    let f2 = fx * fx + fy * fy;
    let mut s = 0.0;
    for l in layers {
        let q = (l.index / wavelength_um).powi(2) - f2;
        if q <= 0.0 {
            return None;
        }
        s += l.thickness_um / q.sqrt();
    }
    Some([fx * s, fy * s])
}

impl BandLimit {
    /// Whether a component whose lateral walk is `walk_um` (from [`walk`]) lands inside the
    /// allowed range around the output offset: the one test of the band limit.
    pub fn admits(&self, walk_um: [f64; 2]) -> bool {
        (walk_um[0] - self.offset_um[0]).abs() <= self.half_range_um[0]
            && (walk_um[1] - self.offset_um[1]).abs() <= self.half_range_um[1]
    }

    /// Matsushima's rule for a grid: kernel within half the window.
    pub fn matsushima(grid: &Grid, offset_um: [f64; 2]) -> Self {
        let h = 0.5 * grid.width_um();
        BandLimit {
            offset_um,
            half_range_um: [h, h],
        }
    }
}
