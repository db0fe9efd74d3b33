//! The truncated set of Fourier harmonics (diffraction orders) `(m, n)`, `|m|, |n| <= N`, and
//! their normalised in-plane wave vectors `kx = kx0 + m lambda / a`, `ky = ky0 + n lambda / a`.

/// The square truncation `|m|, |n| <= n_max`: `(2 n_max + 1)^2` orders.
#[derive(Debug, Clone, PartialEq)]
pub struct Harmonics {
    /// Highest harmonic per direction.
    pub n_max: usize,
    /// The orders `(m, n)`, `m` major.
    pub orders: Vec<(i32, i32)>,
}

impl Harmonics {
    /// All orders with `|m|, |n| <= n_max`.
    pub fn new(n_max: usize) -> Self {
        let n = n_max as i32;
        let orders = (-n..=n)
            .flat_map(|m| (-n..=n).map(move |k| (m, k)))
            .collect();
        Harmonics { n_max, orders }
    }

    /// Number of orders `M`.
    pub fn len(&self) -> usize {
        self.orders.len()
    }

    /// Always false (there is at least the zero order).
    pub fn is_empty(&self) -> bool {
        self.orders.is_empty()
    }

    /// Index of the zero order.
    pub fn zero(&self) -> usize {
        self.len() / 2
    }

    /// Normalised wave vectors `(kx, ky) / k0` of every order for incidence `(kx0, ky0) / k0`
    /// on a square lattice of pitch `pitch_um` at `wavelength_um`.
    pub fn wave_vectors(
        &self,
        kx0: f64,
        ky0: f64,
        wavelength_um: f64,
        pitch_um: f64,
    ) -> (Vec<f64>, Vec<f64>) {
        let g = wavelength_um / pitch_um;
        self.orders
            .iter()
            .map(|&(m, n)| (kx0 + m as f64 * g, ky0 + n as f64 * g))
            .unzip()
    }
}
