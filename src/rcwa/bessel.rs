//! Bessel function of the first kind of order one, `J1(x)`, accurate to about 1e-14 absolute:
//! the power series for |x| < 12 and the Hankel asymptotic expansion beyond (no crate in the
//! dependency tree provides it).

use std::f64::consts::PI;

/// `J1(x)` for real `x` (odd: `J1(-x) = -J1(x)`).
pub fn bessel_j1(x: f64) -> f64 {
    if x < 0.0 {
        return -bessel_j1(-x);
    }
    if x < 12.0 {
        series(x)
    } else {
        asymptotic(x)
    }
}

/// `2 J1(x) / x`, the normalised form of a disc's Fourier transform (1 at x = 0).
pub fn jinc(x: f64) -> f64 {
    if x.abs() < 1e-8 {
        1.0 - x * x / 8.0
    } else {
        2.0 * bessel_j1(x) / x
    }
}

/// Power series `sum (-1)^k (x/2)^(2k+1) / (k! (k+1)!)`.
fn series(x: f64) -> f64 {
    let h = 0.5 * x;
    let h2 = h * h;
    let mut term = h;
    let mut sum = h;
    let mut k = 0.0;
    loop {
        k += 1.0;
        term *= -h2 / (k * (k + 1.0));
        sum += term;
        if term.abs() < 1e-17 * sum.abs().max(1e-300) && k > 3.0 {
            break;
        }
        if k > 200.0 {
            break;
        }
    }
    sum
}

/// Hankel's expansion `sqrt(2/(pi x)) (P cos w - Q sin w)`, `w = x - 3 pi / 4`, summed until
/// the terms stop decreasing.
fn asymptotic(x: f64) -> f64 {
    let mu = 4.0; // 4 nu^2 for nu = 1
    let mut p = 1.0;
    let mut q = 0.0;
    let mut term = 1.0; // a_k / x^k, with the sign pattern applied below
    let mut last = f64::INFINITY;
    for k in 1..60 {
        let kf = k as f64;
        let odd = 2.0 * kf - 1.0;
        term *= (mu - odd * odd) / (kf * 8.0 * x);
        if term.abs() >= last {
            break;
        }
        last = term.abs();
        // a_k terms: k odd go to Q with sign (-1)^((k-1)/2), k even to P with (-1)^(k/2).
        match k % 4 {
            1 => q += term,
            2 => p -= term,
            3 => q -= term,
            _ => p += term,
        }
        if term.abs() < 1e-17 {
            break;
        }
    }
    let w = x - 0.75 * PI;
    (2.0 / (PI * x)).sqrt() * (p * w.cos() - q * w.sin())
}
