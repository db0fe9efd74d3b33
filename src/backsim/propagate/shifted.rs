//! The shifted (off-axis) transfer function (Matsushima 2010): to compute the field in an
//! output window whose centre is offset by (X, Y) from the input window's, the transfer
//! function is multiplied by `exp(+i 2 pi (f_x X + f_y Y))` and band-limited about the offset
//! (see [`super::bandlimit`]), so that the window follows a tilted beam without a larger grid.

use super::{Grid, Layer};
use num_complex::Complex64;
use std::f64::consts::TAU;

/// Phase (rad) of the layered transfer function, exp(+i k n d) per layer, at (fx, fy), plus
/// the shift term, for a propagating component; `None` if evanescent in a layer.
pub fn phase(
    layers: &[Layer],
    wavelength_um: f64,
    fx: f64,
    fy: f64,
    offset_um: [f64; 2],
) -> Option<f64> {
    let f2 = fx * fx + fy * fy;
    let mut ph = 0.0;
    for l in layers {
        let q = (l.index / wavelength_um).powi(2) - f2;
        if q <= 0.0 {
            return None;
        }
        ph += l.thickness_um * q.sqrt();
    }
    Some(TAU * (ph + fx * offset_um[0] + fy * offset_um[1]))
}

/// `exp(i phase)` for the component (fx, fy), zero if evanescent.
pub fn transfer(
    layers: &[Layer],
    wavelength_um: f64,
    fx: f64,
    fy: f64,
    offset_um: [f64; 2],
) -> Complex64 {
    phase(layers, wavelength_um, fx, fy, offset_um)
        .map_or(Complex64::new(0.0, 0.0), |p| Complex64::from_polar(1.0, p))
}

/// The offset of an output window, from the centres of two grids of the same pitch.
pub fn offset(input: &Grid, output: &Grid) -> [f64; 2] {
    [output.cx_um - input.cx_um, output.cy_um - input.cy_um]
}
