//! Maps a reader can read: a 2-D array drawn as an image on axes in um, with a colour bar
//! carrying its units, on a linear or a logarithmic scale (PSFs span five decades), with
//! outlines (an image circle, a sensor's active area) drawn over it. One colour map for every
//! map of the project (viridis; white where a sample has no data), so a colour means the
//! same thing in every figure.
//!
//! Written as PNG (plotters' bitmap backend for the axes and labels, the map's pixels painted
//! into its plotting area, nearest sample) and as SVG (the map a PNG inside the SVG, the axes,
//! labels and bar SVG); both have the same geometry.

use super::{escape as esc, plot_err};
use crate::error::{Error, Result};
use base64::Engine as _;
use image::ImageEncoder;
use plotters::prelude::*;
use plotters::style::text_anchor;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A sampled map, row-major `[y][x]` with y ascending; sample (i, j) at
/// (`x0_um + i dx_um`, `y0_um + j dy_um`). Non-finite samples are "no data" (white).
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

/// A polyline in um drawn over the map.
#[derive(Debug, Clone, PartialEq)]
pub struct Outline {
    pub points: Vec<(f64, f64)>,
    pub rgb: [u8; 3],
}

impl Outline {
    /// A circle of `radius_um` about (cx, cy), 181 points.
    pub fn circle(cx: f64, cy: f64, radius_um: f64, rgb: [u8; 3]) -> Self {
        let points = (0..=180)
            .map(|k| {
                let t = k as f64 * std::f64::consts::TAU / 180.0;
                (cx + radius_um * t.cos(), cy + radius_um * t.sin())
            })
            .collect();
        Outline { points, rgb }
    }

    /// The rectangle of half-sizes (hx, hy) about (cx, cy).
    pub fn rect(cx: f64, cy: f64, hx: f64, hy: f64, rgb: [u8; 3]) -> Self {
        let points = vec![
            (cx - hx, cy - hy),
            (cx + hx, cy - hy),
            (cx + hx, cy + hy),
            (cx - hx, cy + hy),
            (cx - hx, cy - hy),
        ];
        Outline { points, rgb }
    }
}

/// How a map is drawn: its title, the colour bar's label (with units), the scale, outlines.
#[derive(Debug, Clone, PartialEq)]
pub struct MapStyle {
    pub title: String,
    pub bar_label: String,
    pub scale: Scale,
    pub outlines: Vec<Outline>,
}

impl MapStyle {
    /// A style without outlines.
    pub fn new(title: impl Into<String>, bar_label: impl Into<String>, scale: Scale) -> Self {
        MapStyle {
            title: title.into(),
            bar_label: bar_label.into(),
            scale,
            outlines: Vec::new(),
        }
    }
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

/// The colour of a scaled value in [0, 1]; white when it is not finite (no data).
pub fn colour(t: f64) -> [u8; 3] {
    if !t.is_finite() {
        return [255, 255, 255];
    }
    let t = t.clamp(0.0, 1.0);
    let x = t * (VIRIDIS.len() - 1) as f64;
    let k = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - k as f64;
    let mut c = [0u8; 3];
    for (i, v) in c.iter_mut().enumerate() {
        *v = (VIRIDIS[k][i] + f * (VIRIDIS[k + 1][i] - VIRIDIS[k][i])).round() as u8;
    }
    c
}

/// Left, top, bottom and right margins and the long side of the plotting area (px).
const ML: f64 = 80.0;
const MT: f64 = 40.0;
const MB: f64 = 60.0;
const MR: f64 = 160.0;
const S: f64 = 560.0;

/// A tick step of 1, 2 or 5 times a power of ten giving about 5 ticks.
pub fn tick_step(span: f64) -> f64 {
    let raw = span / 5.0;
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * p)
        .find(|&s| s >= raw)
        .unwrap_or(10.0 * p)
}

/// The geometry shared by the PNG and the SVG.
struct Layout {
    /// Sample-edge extent (um).
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
    /// Plotting area (px).
    w: f64,
    h: f64,
    /// Whole figure (px).
    tw: u32,
    th: u32,
    /// The largest finite sample.
    max: f64,
    /// The colour bar's top and height (px), beside the plotting area.
    bar_top: f64,
    bar_h: f64,
}

/// Characters per line of the colour bar's label (at most four lines are planned for).
const BAR_WRAP: usize = 22;

impl Layout {
    fn of(map: &Map) -> Self {
        let (nx, ny) = (map.nx.max(1), map.ny.max(1));
        // A degenerate grid (a step not positive and finite, an origin not finite) is drawn
        // on unit steps from 0 rather than on NaN coordinates.
        let step = |d: f64| if d.is_finite() && d > 0.0 { d } else { 1.0 };
        let at = |v: f64| if v.is_finite() { v } else { 0.0 };
        let (dx, dy) = (step(map.dx_um), step(map.dy_um));
        let (x0, y0) = (at(map.x0_um) - 0.5 * dx, at(map.y0_um) - 0.5 * dy);
        let (x1, y1) = (x0 + nx as f64 * dx, y0 + ny as f64 * dy);
        let span = (x1 - x0).max(y1 - y0).max(1e-12);
        let (w, h) = (
            ((x1 - x0) / span * S).round().max(1.0),
            ((y1 - y0) / span * S).round().max(1.0),
        );
        let max = map
            .data
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(0.0f64, f64::max);
        // The bar spans the plotting area (at least 220 px), its label lines below it.
        let bar_top = MT + 10.0;
        let bar_h = (h - 20.0).max(220.0);
        let below = bar_top + bar_h + 22.0 + 15.0 * 4.0;
        Layout {
            x0,
            y0,
            x1,
            y1,
            w,
            h,
            tw: (ML + w + MR) as u32,
            th: (MT + h + MB).max(below).ceil() as u32,
            max,
            bar_top,
            bar_h,
        }
    }

    /// The scaled value of a sample in [0, 1] (NaN stays NaN: no data).
    fn t(&self, v: f64, scale: Scale) -> f64 {
        if !v.is_finite() {
            return f64::NAN;
        }
        if self.max <= 0.0 {
            return 0.0;
        }
        match scale {
            Scale::Linear => v / self.max,
            Scale::Log { decades } => {
                let r = (v / self.max).max(10f64.powf(-decades));
                1.0 + r.log10() / decades
            }
        }
    }

    /// The map's pixels at its own resolution, row 0 the largest y.
    fn rgb(&self, map: &Map, scale: Scale) -> Vec<u8> {
        let (nx, ny) = (map.nx.max(1), map.ny.max(1));
        let mut rgb = vec![0u8; nx * ny * 3];
        for j in 0..ny {
            for i in 0..nx {
                let v = map
                    .data
                    .get((ny - 1 - j) * nx + i)
                    .copied()
                    .unwrap_or(f64::NAN);
                rgb[(j * nx + i) * 3..(j * nx + i) * 3 + 3]
                    .copy_from_slice(&colour(self.t(v, scale)));
            }
        }
        rgb
    }

    /// The colour bar's labels: (fraction up the bar, text).
    fn bar_labels(&self, scale: Scale) -> Vec<(f64, String)> {
        if self.max <= 0.0 {
            return vec![(0.0, "every sample 0 or none".into())];
        }
        match scale {
            Scale::Linear => vec![
                (0.0, "0".into()),
                (0.5, format!("{:.3e}", 0.5 * self.max)),
                (1.0, format!("{:.3e}", self.max)),
            ],
            Scale::Log { decades } => (0..=decades.floor() as i64)
                .map(|d| {
                    (
                        1.0 - d as f64 / decades,
                        format!("{:.2e}", self.max * 10f64.powi(-d as i32)),
                    )
                })
                .collect(),
        }
    }

    /// Ticks over [lo, hi] at a step for that axis's span, and the digits to print.
    fn ticks(&self, lo: f64, hi: f64) -> (Vec<f64>, usize) {
        let step = tick_step((hi - lo).max(1e-12));
        let digits = if step >= 1.0 {
            0
        } else {
            (-step.log10().floor()) as usize
        };
        let mut v = (lo / step).ceil() * step;
        let mut out = Vec::new();
        while v <= hi + 1e-9 * step {
            out.push(v);
            v += step;
        }
        (out, digits)
    }
}

fn label(v: f64, digits: usize) -> String {
    // No "-0".
    let v = if v.abs() < 1e-12 { 0.0 } else { v };
    format!("{v:.digits$}")
}

/// The map as SVG text: image, axes "x (um)" / "y (um)", colour bar, outlines.
pub fn map_svg(map: &Map, style: &MapStyle) -> String {
    let l = Layout::of(map);
    let (nx, ny) = (map.nx.max(1), map.ny.max(1));
    let rgb = l.rgb(map, style.scale);
    let mut png = Vec::new();
    let _ = image::codecs::png::PngEncoder::new(&mut png).write_image(
        &rgb,
        nx as u32,
        ny as u32,
        image::ExtendedColorType::Rgb8,
    );
    let (tw, th, w, h) = (l.tw, l.th, l.w, l.h);
    let kx = w / (l.x1 - l.x0);
    let ky = h / (l.y1 - l.y0);
    let mut s = format!(
        "<svg width=\"{tw}\" height=\"{th}\" viewBox=\"0 0 {tw} {th}\" xmlns=\"http://www.w3.org/2000/svg\" font-family=\"sans-serif\"><rect x=\"0\" y=\"0\" width=\"{tw}\" height=\"{th}\" fill=\"#ffffff\"/><text x=\"{}\" y=\"24\" text-anchor=\"middle\" font-size=\"17\">{}</text>",
        ML + w / 2.0,
        esc(&style.title)
    );
    let _ = write!(
        s,
        "<image x=\"{ML}\" y=\"{MT}\" width=\"{w:.2}\" height=\"{h:.2}\" preserveAspectRatio=\"none\" style=\"image-rendering:pixelated\" href=\"data:image/png;base64,{}\"/>",
        base64::engine::general_purpose::STANDARD.encode(&png)
    );
    for o in &style.outlines {
        let pts: Vec<String> = o
            .points
            .iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .map(|&(x, y)| format!("{:.2},{:.2}", ML + (x - l.x0) * kx, MT + (l.y1 - y) * ky))
            .collect();
        let _ = write!(
            s,
            "<svg x=\"{ML}\" y=\"{MT}\" width=\"{w:.2}\" height=\"{h:.2}\" viewBox=\"{ML} {MT} {w:.2} {h:.2}\" overflow=\"hidden\"><polyline points=\"{}\" fill=\"none\" stroke=\"rgb({},{},{})\" stroke-width=\"2\"/></svg>",
            pts.join(" "),
            o.rgb[0],
            o.rgb[1],
            o.rgb[2]
        );
    }
    let _ = write!(
        s,
        "<rect x=\"{ML}\" y=\"{MT}\" width=\"{w:.2}\" height=\"{h:.2}\" fill=\"none\" stroke=\"#000\"/>"
    );
    let (xt, digits) = l.ticks(l.x0, l.x1);
    for v in xt {
        let px = ML + (v - l.x0) * kx;
        let _ = write!(s, "<line x1=\"{px:.2}\" y1=\"{:.2}\" x2=\"{px:.2}\" y2=\"{:.2}\" stroke=\"#000\"/><text x=\"{px:.2}\" y=\"{:.2}\" text-anchor=\"middle\" font-size=\"13\">{}</text>", MT + h, MT + h + 6.0, MT + h + 22.0, label(v, digits));
    }
    let (yt, digits) = l.ticks(l.y0, l.y1);
    for v in yt {
        let py = MT + (l.y1 - v) * ky;
        let _ = write!(s, "<line x1=\"{}\" y1=\"{py:.2}\" x2=\"{ML}\" y2=\"{py:.2}\" stroke=\"#000\"/><text x=\"{}\" y=\"{:.2}\" text-anchor=\"end\" font-size=\"13\">{}</text>", ML - 6.0, ML - 9.0, py + 4.0, label(v, digits));
    }
    let _ = write!(s, "<text x=\"{:.2}\" y=\"{:.2}\" text-anchor=\"middle\" font-size=\"14\">x (um)</text><text x=\"18\" y=\"{:.2}\" text-anchor=\"middle\" font-size=\"14\" transform=\"rotate(-90 18 {:.2})\">y (um)</text>", ML + w / 2.0, MT + h + 46.0, MT + h / 2.0, MT + h / 2.0);
    // Colour bar: 32 steps.
    let (bx, by, bh) = (ML + w + 24.0, l.bar_top, l.bar_h);
    for q in 0..32 {
        let c = colour((q as f64 + 0.5) / 32.0);
        let y = by + bh * (1.0 - (q + 1) as f64 / 32.0);
        let _ = write!(
            s,
            "<rect x=\"{bx:.2}\" y=\"{y:.2}\" width=\"20\" height=\"{:.2}\" fill=\"rgb({},{},{})\"/>",
            bh / 32.0 + 0.5,
            c[0],
            c[1],
            c[2]
        );
    }
    let _ = write!(
        s,
        "<rect x=\"{bx:.2}\" y=\"{by}\" width=\"20\" height=\"{bh}\" fill=\"none\" stroke=\"#000\"/>"
    );
    for (f, t) in l.bar_labels(style.scale) {
        let y = by + bh * (1.0 - f);
        let _ = write!(s, "<line x1=\"{:.2}\" y1=\"{y:.2}\" x2=\"{:.2}\" y2=\"{y:.2}\" stroke=\"#000\"/><text x=\"{:.2}\" y=\"{:.2}\" font-size=\"12\">{}</text>", bx + 20.0, bx + 25.0, bx + 28.0, y + 4.0, esc(&t));
    }
    for (k, line) in wrap(&style.bar_label, BAR_WRAP).iter().enumerate() {
        let _ = write!(
            s,
            "<text x=\"{:.2}\" y=\"{:.2}\" font-size=\"12\">{}</text>",
            bx - 10.0,
            by + bh + 22.0 + 15.0 * k as f64,
            esc(line)
        );
    }
    s.push_str("</svg>");
    s
}

/// The map as a PNG (the same geometry as [`map_svg`]).
pub fn map_png(map: &Map, style: &MapStyle) -> Result<Vec<u8>> {
    super::ensure_font()?;
    let l = Layout::of(map);
    let (nx, ny) = (map.nx.max(1), map.ny.max(1));
    let (tw, th) = (l.tw, l.th);
    let (w, h) = (l.w as u32, l.h as u32);
    let (ml, mt) = (ML as u32, MT as u32);
    let mut buf = vec![255u8; tw as usize * th as usize * 3];
    // Pass 1: title, ticks, labels and the colour bar.
    {
        let root = BitMapBackend::with_buffer(&mut buf, (tw, th)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        draw_frame(&root, &l, style).map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    // The map's pixels into the plotting area, nearest sample.
    let rgb = l.rgb(map, style.scale);
    for py in 0..h {
        let j = ((py as f64 + 0.5) / h as f64 * ny as f64) as usize;
        for px in 0..w {
            let i = ((px as f64 + 0.5) / w as f64 * nx as f64) as usize;
            let src = (j.min(ny - 1) * nx + i.min(nx - 1)) * 3;
            let dst = (((mt + py) * tw + ml + px) * 3) as usize;
            buf[dst..dst + 3].copy_from_slice(&rgb[src..src + 3]);
        }
    }
    // Pass 2: outlines (clipped to the plotting area) and the frame.
    {
        let root = BitMapBackend::with_buffer(&mut buf, (tw, th)).into_drawing_area();
        let area = root.margin(mt, th - mt - h, ml, tw - ml - w);
        let mut chart = ChartBuilder::on(&area)
            .build_cartesian_2d(l.x0..l.x1, l.y0..l.y1)
            .map_err(plot_err)?;
        for o in &style.outlines {
            let c = RGBColor(o.rgb[0], o.rgb[1], o.rgb[2]);
            chart
                .draw_series(LineSeries::new(
                    o.points
                        .iter()
                        .copied()
                        .filter(|p| p.0.is_finite() && p.1.is_finite()),
                    c.stroke_width(2),
                ))
                .map_err(plot_err)?;
        }
        root.draw(&Rectangle::new(
            [(ml as i32, mt as i32), ((ml + w) as i32, (mt + h) as i32)],
            BLACK,
        ))
        .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(&buf, tw, th, image::ExtendedColorType::Rgb8)
        .map_err(|e| Error::numerical("plot", e.to_string()))?;
    Ok(png)
}

/// Title, ticks, axis labels and colour bar on the whole figure.
fn draw_frame<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    l: &Layout,
    style: &MapStyle,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (w, h) = (l.w, l.h);
    let px = |x: f64| (ML + (x - l.x0) / (l.x1 - l.x0) * w).round() as i32;
    let py = |y: f64| (MT + (l.y1 - y) / (l.y1 - l.y0) * h).round() as i32;
    let centre = |s: u32| TextStyle::from(("sans-serif", s).into_font()).color(&BLACK);
    let title = centre(17).pos(text_anchor::Pos::new(
        text_anchor::HPos::Center,
        text_anchor::VPos::Center,
    ));
    root.draw(&Text::new(
        style.title.clone(),
        ((ML + w / 2.0) as i32, 18),
        title,
    ))?;
    let below = centre(13).pos(text_anchor::Pos::new(
        text_anchor::HPos::Center,
        text_anchor::VPos::Top,
    ));
    let left = centre(13).pos(text_anchor::Pos::new(
        text_anchor::HPos::Right,
        text_anchor::VPos::Center,
    ));
    let (xt, digits) = l.ticks(l.x0, l.x1);
    let bottom = (MT + h) as i32;
    for v in xt {
        let x = px(v);
        root.draw(&PathElement::new(vec![(x, bottom), (x, bottom + 6)], BLACK))?;
        root.draw(&Text::new(label(v, digits), (x, bottom + 9), below.clone()))?;
    }
    let (yt, digits) = l.ticks(l.y0, l.y1);
    for v in yt {
        let y = py(v);
        root.draw(&PathElement::new(
            vec![(ML as i32 - 6, y), (ML as i32, y)],
            BLACK,
        ))?;
        root.draw(&Text::new(
            label(v, digits),
            (ML as i32 - 9, y),
            left.clone(),
        ))?;
    }
    root.draw(&Text::new(
        "x (um)",
        ((ML + w / 2.0) as i32, bottom + 32),
        centre(14).pos(text_anchor::Pos::new(
            text_anchor::HPos::Center,
            text_anchor::VPos::Top,
        )),
    ))?;
    root.draw(&Text::new(
        "y (um)",
        (18, (MT + h / 2.0) as i32),
        centre(14)
            .transform(FontTransform::Rotate270)
            .pos(text_anchor::Pos::new(
                text_anchor::HPos::Center,
                text_anchor::VPos::Center,
            )),
    ))?;
    let (bx, by, bh) = ((ML + w + 24.0) as i32, l.bar_top as i32, l.bar_h);
    for q in 0..64 {
        let c = colour((q as f64 + 0.5) / 64.0);
        let y0 = by as f64 + bh * (1.0 - (q + 1) as f64 / 64.0);
        let y1 = by as f64 + bh * (1.0 - q as f64 / 64.0);
        root.draw(&Rectangle::new(
            [(bx, y0.floor() as i32), (bx + 20, y1.ceil() as i32)],
            RGBColor(c[0], c[1], c[2]).filled(),
        ))?;
    }
    root.draw(&Rectangle::new(
        [(bx, by), (bx + 20, by + bh as i32)],
        BLACK,
    ))?;
    let right = TextStyle::from(("sans-serif", 12).into_font())
        .color(&BLACK)
        .pos(text_anchor::Pos::new(
            text_anchor::HPos::Left,
            text_anchor::VPos::Center,
        ));
    for (f, t) in l.bar_labels(style.scale) {
        let y = (by as f64 + bh * (1.0 - f)).round() as i32;
        root.draw(&PathElement::new(vec![(bx + 20, y), (bx + 25, y)], BLACK))?;
        root.draw(&Text::new(t, (bx + 28, y), right.clone()))?;
    }
    for (k, line) in wrap(&style.bar_label, BAR_WRAP).iter().enumerate() {
        root.draw(&Text::new(
            line.clone(),
            (bx - 10, by + bh as i32 + 22 + 15 * k as i32),
            right.clone(),
        ))?;
    }
    Ok(())
}

/// Greedy word wrap at `width` characters.
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for word in text.split_whitespace() {
        match lines.last_mut() {
            Some(l) if l.len() + 1 + word.len() <= width => {
                l.push(' ');
                l.push_str(word);
            }
            _ => lines.push(word.to_string()),
        }
    }
    lines
}

/// Write the map to `<stem>.png` and `<stem>.svg` (atomically); both paths.
pub fn write_map(stem: impl AsRef<Path>, map: &Map, style: &MapStyle) -> Result<Vec<PathBuf>> {
    let stem = stem.as_ref();
    if let Some(parent) = stem.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    }
    let png = PathBuf::from(format!("{}.png", stem.display()));
    let svg = PathBuf::from(format!("{}.svg", stem.display()));
    crate::io::write_atomic(&png, &map_png(map, style)?)?;
    crate::io::write_atomic(&svg, map_svg(map, style).as_bytes())?;
    Ok(vec![png, svg])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp() -> Vec<f64> {
        (0..12).map(|k| k as f64).collect()
    }

    #[test]
    fn the_png_and_the_svg_share_one_geometry_with_the_map_s_aspect() {
        let data = ramp();
        // 4 x 3 samples of 10 x 10 um: 40 x 30 um, plotting area 560 x 420 px.
        let map = Map {
            nx: 4,
            ny: 3,
            data: &data,
            x0_um: -15.0,
            y0_um: -10.0,
            dx_um: 10.0,
            dy_um: 10.0,
        };
        let style = MapStyle::new("t", "v (rad)", Scale::Linear);
        let png = map_png(&map, &style).unwrap();
        let img = image::load_from_memory(&png).unwrap().to_rgb8();
        let l = Layout::of(&map);
        assert_eq!((l.w, l.h), (560.0, 420.0));
        assert_eq!(img.dimensions(), (l.tw, l.th));
        // The top-left sample is (i 0, j 2): value 8 of 11; the bottom-right (3, 0): 3.
        let at = |px: u32, py: u32| img.get_pixel(ML as u32 + px, MT as u32 + py).0;
        assert_eq!(at(70, 70), colour(8.0 / 11.0));
        assert_eq!(at(490, 350), colour(3.0 / 11.0));
        let svg = map_svg(&map, &style);
        assert!(svg.contains(&format!("width=\"{}\"", l.tw)));
        assert!(svg.contains("x (um)") && svg.contains("v (rad)"));
    }

    #[test]
    fn no_data_is_white_and_the_log_bar_is_labelled_in_the_map_s_units() {
        let data = [f64::NAN, 1.0, 0.01, 1e-9];
        let map = Map {
            nx: 2,
            ny: 2,
            data: &data,
            x0_um: 0.0,
            y0_um: 0.0,
            dx_um: 1.0,
            dy_um: 1.0,
        };
        let l = Layout::of(&map);
        let s = Scale::Log { decades: 4.0 };
        assert!(l.t(f64::NAN, s).is_nan());
        assert_eq!(colour(l.t(f64::NAN, s)), [255, 255, 255]);
        assert!((l.t(0.01, s) - 0.5).abs() < 1e-12);
        assert_eq!(l.t(1e-9, s), 0.0);
        let labels: Vec<String> = l.bar_labels(s).into_iter().map(|x| x.1).collect();
        assert_eq!(
            labels,
            ["1.00e0", "1.00e-1", "1.00e-2", "1.00e-3", "1.00e-4"]
        );
        let png = map_png(&map, &MapStyle::new("t", "u", s)).unwrap();
        let img = image::load_from_memory(&png).unwrap().to_rgb8();
        // Sample (0, 0), NaN, is the bottom-left quarter.
        assert_eq!(
            img.get_pixel(ML as u32 + 10, MT as u32 + 550).0,
            [255, 255, 255]
        );
    }

    #[test]
    fn an_empty_or_degenerate_map_draws_finite_geometry() {
        let map = Map {
            nx: 0,
            ny: 3,
            data: &[],
            x0_um: f64::NAN,
            y0_um: 0.0,
            dx_um: 0.0,
            dy_um: -1.0,
        };
        let style = MapStyle::new("t", "u", Scale::Log { decades: 3.0 });
        let svg = map_svg(&map, &style);
        assert!(!svg.contains("NaN") && !svg.contains("inf"), "{svg}");
        assert!(svg.contains("every sample 0 or none"));
        let png = map_png(&map, &style).unwrap();
        assert!(image::load_from_memory(&png).is_ok());
    }

    #[test]
    fn ticks_are_one_two_or_five_times_a_power_of_ten() {
        assert_eq!(tick_step(10.0), 2.0);
        assert_eq!(tick_step(1000.0), 200.0);
        assert_eq!(tick_step(3.0), 1.0);
        assert!((tick_step(0.07) - 0.02).abs() < 1e-15);
    }
}
