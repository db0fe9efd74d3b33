//! A sum of space-invariant convolutions, the common core of the sector and low-rank methods:
//! image = sum over terms t of kernel_t (*) (source map_t), each convolution by FFT on a grid
//! padded by the kernel's reach (linear, not circular: nothing wraps). Terms are summed in
//! fixed chunks, so the bytes do not depend on the thread count.

use super::kernel::KernelGrid;
use crate::fft2::{good_size, Fft2};
use crate::progress::Progress;
use num_complex::Complex64;
use rayon::prelude::*;

/// Terms per parallel chunk.
const CHUNK: usize = 16;

/// The image (`n x n` cells) of `terms` convolutions: `fill(t, map, kernel)` writes term `t`'s
/// source map (`n x n`, zeroed) and kernel (`side x side`, source at the centre).
pub fn sum<F>(n: usize, kg: &KernelGrid, terms: usize, fill: F, progress: &Progress) -> Vec<f64>
where
    F: Fn(usize, &mut [f64], &mut [f64]) + Sync,
{
    let h = kg.half;
    let side = kg.side();
    let s = good_size(n + 2 * h);
    let fft = Fft2::new(s);
    let idx: Vec<usize> = (0..terms).collect();
    let partial: Vec<Vec<Complex64>> = idx
        .par_chunks(CHUNK)
        .map(|chunk| {
            let mut acc = vec![Complex64::new(0.0, 0.0); s * s];
            let mut a = vec![Complex64::new(0.0, 0.0); s * s];
            let mut kp = vec![Complex64::new(0.0, 0.0); s * s];
            let mut map = vec![0.0; n * n];
            let mut k = vec![0.0; side * side];
            let mut tmp = Vec::with_capacity(s * s);
            for &t in chunk {
                map.fill(0.0);
                k.fill(0.0);
                fill(t, &mut map, &mut k);
                a.fill(Complex64::new(0.0, 0.0));
                for y in 0..n {
                    for x in 0..n {
                        a[(y + h) * s + x + h] = Complex64::new(map[y * n + x], 0.0);
                    }
                }
                kp.fill(Complex64::new(0.0, 0.0));
                for ky in 0..side {
                    let yy = (ky + s - h) % s;
                    for kx in 0..side {
                        let xx = (kx + s - h) % s;
                        kp[yy * s + xx] = Complex64::new(k[ky * side + kx], 0.0);
                    }
                }
                fft.forward(&mut a, &mut tmp);
                fft.forward(&mut kp, &mut tmp);
                for ((o, x), y) in acc.iter_mut().zip(&a).zip(&kp) {
                    *o += x * y;
                }
                progress.inc(1);
            }
            acc
        })
        .collect();
    let mut acc = vec![Complex64::new(0.0, 0.0); s * s];
    for p in partial {
        for (o, v) in acc.iter_mut().zip(p) {
            *o += v;
        }
    }
    let mut tmp = Vec::with_capacity(s * s);
    fft.inverse(&mut acc, &mut tmp);
    let mut img = vec![0.0; n * n];
    for y in 0..n {
        for x in 0..n {
            img[y * n + x] = acc[(y + h) * s + x + h].re;
        }
    }
    img
}
