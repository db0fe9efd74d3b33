//! Inference: a whole flat-fielded image through the network, padded to the network's
//! multiple and cropped back, on the CPU without gradients.

use super::batch::{whole, IN_CHANNELS, OUT_CHANNELS};
use super::net::{Net, MULTIPLE};
use burn::prelude::*;

/// The restored image of the flat-fielded `planes` (`n x n` per channel, white = 1).
pub fn restore_image(net: &Net, planes: &[Vec<f32>; 3], n: usize, d: &Device) -> [Vec<f32>; 3] {
    let m = n.next_multiple_of(MULTIPLE);
    let x: Tensor<4> = Tensor::from_data(
        TensorData::new(whole(planes, n, m), [1, IN_CHANNELS, m, m]),
        d,
    );
    let y = net.forward(x);
    let v: Vec<f32> = y
        .into_data()
        .try_to_vec::<f32>()
        .unwrap_or_else(|_| vec![0.0; OUT_CHANNELS * m * m]);
    let mm = m * m;
    [0, 1, 2].map(|c| {
        (0..n * n)
            .map(|i| v[c * mm + (i / n) * m + i % n])
            .collect()
    })
}
