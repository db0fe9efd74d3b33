//! Maps a reader can read: a 2-D array drawn as an image on axes in um, with a colour bar
//! carrying its units, on a linear or a logarithmic scale (PSFs span five decades). The image
//! is a PNG inside the SVG; the axes, labels and bar are SVG.

use base64::Engine as _;
use image::ImageEncoder;
use std::fmt::Write as _;

/// A sampled map, row-major `[y][x]` with y ascending; sample (i, j) at
/// (`x0_um + i dx_um`, `y0_um + j dy_um`).
pub struct Map<'a> {
    pub nx: usize,
    pub ny: usize,
    pub data: &'a [f64],
    pub x0_um: f64,
    pub y0_um: f64,
    pub dx_um: f64,
    pub dy_um: f64,
}

/// The colour scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Scale {
    /// 0 to the maximum.
    Linear,
    /// log10 of value / maximum over this many decades below the maximum.
    Log { decades: f64 },
}

/// Viridis at nine stops (matplotlib's), interpolated linearly.
const VIRIDIS: [[f64; 3]; 9] = [
    [68.0, 1.0, 84.0],
    [71.0, 44.0, 122.0],
    [59.0, 81.0, 139.0],
    [44.0, 113.0, 142.0],
    [33.0, 144.0, 141.0],
    [39.0, 173.0, 129.0],
    [92.0, 200.0, 99.0],
    [170.0, 220.0, 50.0],
    [253.0, 231.0, 37.0],
];

fn colour(t: f64) -> [u8; 3] {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (VIRIDIS.len() - 1) as f64;
    let k = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - k as f64;
    let mut c = [0u8; 3];
    for (i, v) in c.iter_mut().enumerate() {
        *v = (VIRIDIS[k][i] + f * (VIRIDIS[k + 1][i] - VIRIDIS[k][i])).round() as u8;
    }
    c
}

const ML: f64 = 80.0;
const MT: f64 = 40.0;
const MB: f64 = 60.0;
const MR: f64 = 150.0;
const S: f64 = 560.0;

/// A tick step of 1, 2 or 5 times a power of ten giving about 5 ticks (shared by the
/// report's maps and mask drawings).
pub(super) fn tick_step(span: f64) -> f64 {
    let raw = span / 5.0;
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * p)
        .find(|&s| s >= raw)
        .unwrap_or(10.0 * p)
}

/// The map as SVG: image, axes "x (um)" / "y (um)", colour bar labelled `bar_label`.
pub fn map_svg(map: &Map, title: &str, bar_label: &str, scale: Scale) -> String {
    let (nx, ny) = (map.nx.max(1), map.ny.max(1));
    let max = map
        .data
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    let t = |v: f64| -> f64 {
        if max <= 0.0 {
            return 0.0;
        }
        match scale {
            Scale::Linear => v / max,
            Scale::Log { decades } => {
                let r = (v / max).max(10f64.powf(-decades));
                1.0 + r.log10() / decades
            }
        }
    };
    let mut rgb = vec![0u8; nx * ny * 3];
    for j in 0..ny {
        for i in 0..nx {
            // Image row 0 is the top: the largest y.
            let v = map
                .data
                .get((ny - 1 - j) * nx + i)
                .copied()
                .unwrap_or(f64::NAN);
            rgb[(j * nx + i) * 3..(j * nx + i) * 3 + 3].copy_from_slice(&colour(t(v)));
        }
    }
    let mut png = Vec::new();
    let _ = image::codecs::png::PngEncoder::new(&mut png).write_image(
        &rgb,
        nx as u32,
        ny as u32,
        image::ExtendedColorType::Rgb8,
    );
    // Extent: sample edges.
    let (x0, y0) = (map.x0_um - 0.5 * map.dx_um, map.y0_um - 0.5 * map.dy_um);
    let (x1, y1) = (x0 + nx as f64 * map.dx_um, y0 + ny as f64 * map.dy_um);
    let span = (x1 - x0).max(y1 - y0).max(1e-12);
    let k = S / span;
    let (w, h) = ((x1 - x0) * k, (y1 - y0) * k);
    let (tw, th) = (ML + S + MR, MT + S + MB);
    let mut s = format!(
        "<svg width=\"{tw}\" height=\"{th}\" viewBox=\"0 0 {tw} {th}\" xmlns=\"http://www.w3.org/2000/svg\" font-family=\"sans-serif\"><rect x=\"0\" y=\"0\" width=\"{tw}\" height=\"{th}\" fill=\"#ffffff\"/><text x=\"{}\" y=\"24\" text-anchor=\"middle\" font-size=\"17\">{}</text>",
        ML + S / 2.0,
        super::page::esc(title)
    );
    let _ = write!(
        s,
        "<image x=\"{ML}\" y=\"{MT}\" width=\"{w:.2}\" height=\"{h:.2}\" preserveAspectRatio=\"none\" style=\"image-rendering:pixelated\" href=\"data:image/png;base64,{}\"/><rect x=\"{ML}\" y=\"{MT}\" width=\"{w:.2}\" height=\"{h:.2}\" fill=\"none\" stroke=\"#000\"/>",
        base64::engine::general_purpose::STANDARD.encode(&png)
    );
    let step = tick_step(span);
    let digits = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    let mut v = (x0 / step).ceil() * step;
    while v <= x1 + 1e-9 * step {
        let px = ML + (v - x0) * k;
        let _ = write!(s, "<line x1=\"{px:.2}\" y1=\"{:.2}\" x2=\"{px:.2}\" y2=\"{:.2}\" stroke=\"#000\"/><text x=\"{px:.2}\" y=\"{:.2}\" text-anchor=\"middle\" font-size=\"13\">{}</text>", MT + h, MT + h + 6.0, MT + h + 22.0, super::page::num(Some(v), digits));
        v += step;
    }
    let mut v = (y0 / step).ceil() * step;
    while v <= y1 + 1e-9 * step {
        let py = MT + (y1 - v) * k;
        let _ = write!(s, "<line x1=\"{}\" y1=\"{py:.2}\" x2=\"{ML}\" y2=\"{py:.2}\" stroke=\"#000\"/><text x=\"{}\" y=\"{:.2}\" text-anchor=\"end\" font-size=\"13\">{}</text>", ML - 6.0, ML - 9.0, py + 4.0, super::page::num(Some(v), digits));
        v += step;
    }
    let _ = write!(s, "<text x=\"{:.2}\" y=\"{:.2}\" text-anchor=\"middle\" font-size=\"14\">x (um)</text><text x=\"18\" y=\"{:.2}\" text-anchor=\"middle\" font-size=\"14\" transform=\"rotate(-90 18 {:.2})\">y (um)</text>", ML + w / 2.0, MT + h + 46.0, MT + h / 2.0, MT + h / 2.0);
    // Colour bar: 32 steps, labelled at its ends and middle.
    let (bx, by, bh) = (ML + S + 24.0, MT + 20.0, S - 80.0);
    for q in 0..32 {
        let c = colour((q as f64 + 0.5) / 32.0);
        let y = by + bh * (1.0 - (q + 1) as f64 / 32.0);
        let _ = write!(
            s,
            "<rect x=\"{bx}\" y=\"{y:.2}\" width=\"20\" height=\"{:.2}\" fill=\"rgb({},{},{})\"/>",
            bh / 32.0 + 0.5,
            c[0],
            c[1],
            c[2]
        );
    }
    let _ = write!(
        s,
        "<rect x=\"{bx}\" y=\"{by}\" width=\"20\" height=\"{bh}\" fill=\"none\" stroke=\"#000\"/>"
    );
    let labels: Vec<(f64, String)> = match scale {
        Scale::Linear => vec![
            (0.0, "0".into()),
            (0.5, format!("{:.3e}", 0.5 * max)),
            (1.0, format!("{max:.3e}")),
        ],
        Scale::Log { decades } => (0..=decades.round() as i64)
            .map(|d| {
                (
                    1.0 - d as f64 / decades,
                    if d == 0 {
                        "1".to_string()
                    } else {
                        format!("1e-{d}")
                    },
                )
            })
            .collect(),
    };
    for (f, l) in labels {
        let y = by + bh * (1.0 - f);
        let _ = write!(s, "<line x1=\"{}\" y1=\"{y:.2}\" x2=\"{}\" y2=\"{y:.2}\" stroke=\"#000\"/><text x=\"{}\" y=\"{:.2}\" font-size=\"12\">{}</text>", bx + 20.0, bx + 25.0, bx + 28.0, y + 4.0, super::page::esc(&l));
    }
    let _ = write!(
        s,
        "<text x=\"{bx}\" y=\"{:.2}\" font-size=\"12\">{}</text>",
        by + bh + 22.0,
        super::page::esc(bar_label)
    );
    s.push_str("</svg>");
    s
}
