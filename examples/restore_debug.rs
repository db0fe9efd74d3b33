use metafab::restore::metrics::edge_mtf::{slanted_edge, Roi};
use metafab::restore::metrics::Plane;
fn main() {
    // restored.npy from metafab restore of the edge capture
    let p = std::env::args().nth(1).unwrap();
    let (shape, d) = metafab::npy::read_npy(&p, 1 << 30).unwrap();
    let n = shape[0];
    let g: Vec<f64> = (0..n * n).map(|i| d[i * 3 + 1]).collect();
    let plane = Plane::new(&g, n, n, "g").unwrap();
    let c = n / 2;
    let e = slanted_edge(
        &plane,
        Roi {
            x0: c - 20,
            y0: c - 40,
            width: 40,
            height: 80,
        },
    )
    .unwrap();
    println!("angle {} mtf50 {:?}", e.angle_deg, e.mtf50);
    for (f, m) in e.frequencies.iter().zip(&e.mtf).step_by(4) {
        print!("{f:.3}:{m:.3} ");
    }
    println!();
}
