//! The CIEDE2000 colour difference (CIE 142-2001) between two CIELAB colours, implemented as
//! Sharma, Wu and Dalal (2005, Color Res. Appl. 30(1) 21-30) write it out, with their notes
//! on the hue of achromatic colours (h' = 0 where a' = b = 0; the hue difference is 0 and
//! the mean hue is the sum when either chroma is 0) and on the mean hue across the 0/360
//! degree cut. Parametric factors kL = kC = kH = 1. Angles in degrees inside, as the paper.
//! Symmetric in its two arguments (every asymmetric term enters squared or as a product of
//! two antisymmetric ones).

use super::lab::Lab;

/// CIEDE2000 difference between `x` and `y` (kL = kC = kH = 1).
pub fn delta_e00(x: Lab, y: Lab) -> f64 {
    let pow7 = |v: f64| v.powi(7);
    let p25 = pow7(25.0);
    let c1 = x.a.hypot(x.b);
    let c2 = y.a.hypot(y.b);
    let c_mean = 0.5 * (c1 + c2);
    let g = 0.5 * (1.0 - (pow7(c_mean) / (pow7(c_mean) + p25)).sqrt());
    let (a1, a2) = ((1.0 + g) * x.a, (1.0 + g) * y.a);
    let (cp1, cp2) = (a1.hypot(x.b), a2.hypot(y.b));
    let hue = |b: f64, a: f64| {
        if a == 0.0 && b == 0.0 {
            0.0
        } else {
            let h = b.atan2(a).to_degrees();
            if h < 0.0 {
                h + 360.0
            } else {
                h
            }
        }
    };
    let (h1, h2) = (hue(x.b, a1), hue(y.b, a2));

    let dl = y.l - x.l;
    let dc = cp2 - cp1;
    let chroma_product = cp1 * cp2;
    let dh = if chroma_product == 0.0 {
        0.0
    } else {
        let d = h2 - h1;
        if d > 180.0 {
            d - 360.0
        } else if d < -180.0 {
            d + 360.0
        } else {
            d
        }
    };
    let dh_big = 2.0 * chroma_product.sqrt() * (0.5 * dh).to_radians().sin();

    let l_mean = 0.5 * (x.l + y.l);
    let cp_mean = 0.5 * (cp1 + cp2);
    let h_mean = if chroma_product == 0.0 {
        h1 + h2
    } else if (h1 - h2).abs() <= 180.0 {
        0.5 * (h1 + h2)
    } else if h1 + h2 < 360.0 {
        0.5 * (h1 + h2 + 360.0)
    } else {
        0.5 * (h1 + h2 - 360.0)
    };
    let cosd = |deg: f64| deg.to_radians().cos();
    let t = 1.0 - 0.17 * cosd(h_mean - 30.0)
        + 0.24 * cosd(2.0 * h_mean)
        + 0.32 * cosd(3.0 * h_mean + 6.0)
        - 0.20 * cosd(4.0 * h_mean - 63.0);
    let d_theta = 30.0 * (-((h_mean - 275.0) / 25.0).powi(2)).exp();
    let rc = 2.0 * (pow7(cp_mean) / (pow7(cp_mean) + p25)).sqrt();
    let l50 = (l_mean - 50.0).powi(2);
    let sl = 1.0 + 0.015 * l50 / (20.0 + l50).sqrt();
    let sc = 1.0 + 0.045 * cp_mean;
    let sh = 1.0 + 0.015 * cp_mean * t;
    let rt = -(2.0 * d_theta).to_radians().sin() * rc;
    let (tl, tc, th) = (dl / sl, dc / sc, dh_big / sh);
    (tl * tl + tc * tc + th * th + rt * tc * th).max(0.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lab(l: f64, a: f64, b: f64) -> Lab {
        Lab { l, a, b }
    }

    #[test]
    fn identical_colours_give_zero() {
        for c in [
            lab(50.0, 0.0, 0.0),
            lab(0.0, 0.0, 0.0),
            lab(61.0, -5.0, 29.0),
        ] {
            assert_eq!(delta_e00(c, c), 0.0);
        }
    }

    #[test]
    fn lightness_alone_at_l50_is_the_lightness_difference() {
        // Greys about L = 50: S_L = 1 + 0.015 d^2 / sqrt(20 + d^2) with d = L_mean - 50 = 0.
        let d = delta_e00(lab(49.0, 0.0, 0.0), lab(51.0, 0.0, 0.0));
        assert!((d - 2.0).abs() < 1e-12, "{d}");
    }
}
