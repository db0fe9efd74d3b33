//! Sellmeier dispersion `n^2 - 1 = sum B_i L^2 / (L^2 - C_i^2)` (refractiveindex.info
//! "formula 1", with C_i given as resonance wavelengths in um).

/// Sellmeier coefficients: `n^2 = 1 + a0 + sum b_i L^2 / (L^2 - c_i^2)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Sellmeier {
    /// Constant term added to `n^2 - 1` (0 for Malitson).
    pub a0: f64,
    /// Pairs `(b_i, c_i)`, `c_i` in um.
    pub terms: Vec<(f64, f64)>,
    /// Valid wavelength range in um.
    pub range_um: (f64, f64),
}

impl Sellmeier {
    /// Fused silica, Malitson 1965 (J. Opt. Soc. Am. 55, 1205).
    pub fn malitson_fused_silica() -> Self {
        Sellmeier {
            a0: 0.0,
            terms: vec![
                (0.6961663, 0.0684043),
                (0.4079426, 0.1162414),
                (0.8974794, 9.896161),
            ],
            range_um: (0.21, 6.7),
        }
    }

    /// Refractive index at `l` um (no range check).
    pub fn n(&self, l: f64) -> f64 {
        let l2 = l * l;
        let s: f64 = self.terms.iter().map(|&(b, c)| b * l2 / (l2 - c * c)).sum();
        (1.0 + self.a0 + s).sqrt()
    }
}
