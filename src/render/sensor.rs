//! The sensor: render cells binned into pixels, an exposure that puts the brightest pixel at
//! `exposure` of full well, photon shot noise (Poisson) and read noise (Gaussian) from a seed
//! (rand's StdRng, ChaCha12: the same seed gives the same capture on every machine), and
//! quantisation to 8 or 16 bits, linear in the signal. With a colour filter array
//! ([`SensorOptions::bayer`]) each pixel measures one channel of the RGGB mosaic
//! ([`super::bayer`]): the noise acts on that one value, and the digitised mosaic is
//! demosaiced to three channels.

use super::bayer::{self, Demosaic};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal, Poisson};

/// Sensor settings (defaults: IMX335-like, stated assumptions except the 2.0 um pitch).
#[derive(Debug, Clone, PartialEq)]
pub struct SensorOptions {
    /// Brightest pixel as a fraction of full well.
    pub exposure: f64,
    /// Full-well capacity (electrons).
    pub full_well_e: f64,
    /// Read noise (electrons RMS).
    pub read_noise_e: f64,
    /// Output bits (8 or 16).
    pub bits: u32,
    /// Shot and read noise on (off: the noiseless capture, quantised).
    pub noise: bool,
    pub seed: u64,
    /// An RGGB colour filter array demosaiced this way; `None`: three full channels per pixel
    /// (no colour filter array).
    pub bayer: Option<Demosaic>,
}

impl Default for SensorOptions {
    fn default() -> Self {
        SensorOptions {
            exposure: 0.9,
            full_well_e: 10_000.0,
            read_noise_e: 2.5,
            bits: 8,
            noise: true,
            seed: 1,
            bayer: None,
        }
    }
}

/// Sum `ovs` x `ovs` cells of an `n x n` image into pixels.
pub fn bin(img: &[f64], n: usize, ovs: usize) -> Vec<f64> {
    let m = n / ovs;
    let mut out = vec![0.0; m * m];
    for y in 0..m * ovs {
        for x in 0..m * ovs {
            out[(y / ovs) * m + x / ovs] += img[y * n + x];
        }
    }
    out
}

/// Digital numbers of three channels of `m x m` pixel powers (same scale for all channels:
/// colour balance is the quadrature's). Returns the DNs and the electrons per unit power.
pub fn expose(channels: &[Vec<f64>; 3], o: &SensorOptions) -> ([Vec<u16>; 3], f64) {
    let (dn, gain) = digitise(&[&channels[0], &channels[1], &channels[2]], o);
    let mut it = dn.into_iter();
    let mut next = || it.next().expect("three channels");
    ([next(), next(), next()], gain)
}

/// The capture of three `m x m` channels of pixel powers by the sensor `o`: [`expose`]d as
/// they are, or, with a colour filter array, mosaiced before any noise ([`bayer::mosaic`]),
/// the mosaic exposed (its brightest pixel at `exposure` of full well), and its digital
/// numbers demosaiced ([`bayer::demosaic`]) and rounded to the nearest DN in range. Returns
/// the DNs and the electrons per unit power.
pub fn capture(channels: &[Vec<f64>; 3], m: usize, o: &SensorOptions) -> ([Vec<u16>; 3], f64) {
    let Some(method) = o.bayer else {
        return expose(channels, o);
    };
    let raw = bayer::mosaic(channels, m);
    let (dn, gain) = digitise(&[&raw], o);
    let raw_dn: Vec<f64> = dn[0].iter().map(|&v| v as f64).collect();
    let max_dn = ((1u32 << o.bits) - 1) as f64;
    let rgb = bayer::demosaic(&raw_dn, m, method).map(|c| {
        c.iter()
            .map(|&v| v.round().clamp(0.0, max_dn) as u16)
            .collect()
    });
    (rgb, gain)
}

/// Digital numbers of planes of pixel powers on one scale (the brightest value of all at
/// `exposure` of full well); the noise is drawn plane by plane, pixel by pixel, from one stream.
fn digitise(planes: &[&[f64]], o: &SensorOptions) -> (Vec<Vec<u16>>, f64) {
    let peak = planes
        .iter()
        .flat_map(|c| c.iter())
        .fold(0.0f64, |a, &v| a.max(v));
    let gain = if peak > 0.0 {
        o.exposure * o.full_well_e / peak
    } else {
        0.0
    };
    let max_dn = ((1u32 << o.bits) - 1) as f64;
    let mut rng = rand::rngs::StdRng::seed_from_u64(o.seed);
    let read = Normal::new(0.0, o.read_noise_e.max(0.0)).expect("finite sigma");
    let dn = planes
        .iter()
        .map(|c| {
            c.iter()
                .map(|&p| {
                    let mut e = (p * gain).max(0.0);
                    if o.noise {
                        if e > 0.0 {
                            e = Poisson::new(e).map_or(e, |d| d.sample(&mut rng));
                        }
                        e += read.sample(&mut rng);
                    }
                    (e / o.full_well_e * max_dn).round().clamp(0.0, max_dn) as u16
                })
                .collect()
        })
        .collect();
    (dn, gain)
}
