//! The masks drawn from the GDS files as written (read with the bounded reader, the hierarchy
//! walked once, never flattened): for each face an overview of the die (the posts as a density
//! image with a colour bar, every other polygon drawn) and zooms, drawn polygon by polygon,
//! of the lens centre, the metasurface edge and an alignment mark. Only polygons inside the
//! zoom windows are kept, so the 38.5 M-post metasurface costs one walk and a few hundred
//! kept posts; every kept list is capped.

use super::inputs::{arr, f, get};
use super::page::Image;
use crate::gds::read::{GdsLibrary, Hierarchy, Placement, ReadLimits, WalkLimits};
use base64::Engine as _;
use image::ImageEncoder;
use std::fmt::Write as _;
use std::path::Path;

/// Options of the mask views, every one with a default.
#[derive(Debug, Clone)]
pub struct MaskViewOptions {
    /// Half-width of the centre and edge zooms (um).
    pub zoom_half_um: f64,
    /// Bins a side of the overview's post-density image.
    pub density_bins: usize,
    /// Most polygons kept per view (beyond: counted, and the figure says so).
    pub max_polygons: usize,
    /// Reader limits.
    pub read: ReadLimits,
    /// Walk limits.
    pub walk: WalkLimits,
}

impl Default for MaskViewOptions {
    fn default() -> Self {
        MaskViewOptions {
            zoom_half_um: 2.0,
            density_bins: 256,
            max_polygons: 50_000,
            read: ReadLimits::default(),
            walk: WalkLimits::default(),
        }
    }
}

/// A figure (image, title, definition, source) or (title, why not).
pub type View = Result<(Image, String, String, String), (String, String)>;

/// A rectangle in database units.
#[derive(Debug, Clone, Copy)]
struct Rect {
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
}

impl Rect {
    fn around(c: (f64, f64), half: f64) -> Rect {
        Rect {
            x0: c.0 - half,
            y0: c.1 - half,
            x1: c.0 + half,
            y1: c.1 + half,
        }
    }
    fn hits(&self, b: &Rect) -> bool {
        self.x0 <= b.x1 && b.x0 <= self.x1 && self.y0 <= b.y1 && b.y0 <= self.y1
    }
    fn union(&self, b: &Rect) -> Rect {
        Rect {
            x0: self.x0.min(b.x0),
            y0: self.y0.min(b.y0),
            x1: self.x1.max(b.x1),
            y1: self.y1.max(b.y1),
        }
    }
}

type Poly = ((i16, i16), Vec<(f64, f64)>);

/// What the walk keeps, per thread, merged.
struct Acc {
    density: Vec<u32>,
    posts: u64,
    windows: Vec<Vec<Poly>>,
    window_over: Vec<u64>,
    others: Vec<Poly>,
    others_over: u64,
}

/// The layer map of layout.json: name -> (layer, datatype).
fn layers(layout: Option<&serde_json::Value>) -> Vec<(String, (i16, i16))> {
    let mut v = Vec::new();
    if let Some(m) = layout
        .and_then(|l| l.get("layers"))
        .and_then(|m| m.as_object())
    {
        for (k, x) in m {
            if let (Some(a), Some(b)) = (
                x.get(0).and_then(|a| a.as_i64()),
                x.get(1).and_then(|a| a.as_i64()),
            ) {
                v.push((k.clone(), (a as i16, b as i16)));
            }
        }
    }
    v
}

fn colour(name: &str) -> (&'static str, &'static str) {
    // (fill, stroke)
    match name {
        "posts" => ("#1f4e79", "none"),
        "aperture" => ("#7f7f7f", "none"),
        "marks" => ("#d62728", "none"),
        "keepout" => ("none", "#ff7f0e"),
        "outline" => ("none", "#2ca02c"),
        "labels" => ("#9467bd", "none"),
        _ => ("#17becf", "none"),
    }
}

/// Every view of both faces.
pub fn views(dir: &Path, layout: Option<&serde_json::Value>, opts: &MaskViewOptions) -> Vec<View> {
    let lay = layers(layout);
    let dbu_nm = layout.and_then(|l| f(l, &["dbu_nm"]));
    let mut out = Vec::new();
    let faces = [
        (
            "metasurface",
            crate::io::names::METASURFACE_GDS,
            "metasurface_face_dbu",
        ),
        (
            "aperture",
            crate::io::names::APERTURE_GDS,
            "aperture_face_dbu",
        ),
    ];
    for (face, file, marks_key) in faces {
        let path = dir.join(file);
        let title = format!("{face} face ({file})");
        if !path.is_file() {
            out.push(Err((title, format!("no {file}"))));
            continue;
        }
        let lib = match GdsLibrary::read(&path, &opts.read) {
            Ok(l) => l,
            Err(e) => {
                out.push(Err((title, e.to_string())));
                continue;
            }
        };
        let um = 1e-3 * lib.dbu_nm();
        if let Some(d) = dbu_nm {
            if (d - lib.dbu_nm()).abs() > 1e-9 * d {
                out.push(Err((
                    title,
                    format!("database unit {} nm, layout.json says {d} nm", lib.dbu_nm()),
                )));
                continue;
            }
        }
        let h = match Hierarchy::new(&lib, None, &opts.walk) {
            Ok(h) => h,
            Err(e) => {
                out.push(Err((
                    title,
                    crate::gds::read::gds_error(&path, e).to_string(),
                )));
                continue;
            }
        };
        // Windows in dbu: centre, edge, the first mark.
        let centre = layout
            .and_then(|l| get(l, &["lattice", "phase_centre_um"]))
            .and_then(|c| Some((c.get(0)?.as_f64()? / um, c.get(1)?.as_f64()? / um)))
            .unwrap_or((0.0, 0.0));
        let half = opts.zoom_half_um / um;
        let mut windows: Vec<(String, Rect, String)> = Vec::new();
        if face == "metasurface" {
            windows.push((
                "centre".into(),
                Rect::around(centre, half),
                "the posts at the lens axis (the phase centre)".into(),
            ));
            if let Some(r) = layout.and_then(|l| f(l, &["lattice", "radius_dbu"])) {
                windows.push(("edge".into(), Rect::around((centre.0 + r, centre.1), half), "the metasurface's edge on the +x axis: posts inside the lattice radius, none beyond".into()));
            }
        }
        let mark_half = layout
            .and_then(|l| f(l, &["marks", "half_keepout_dbu"]))
            .unwrap_or(half)
            * 1.1;
        if let Some(m) = layout
            .and_then(|l| get(l, &["marks", marks_key]))
            .and_then(|m| m.get(0))
            .and_then(|c| Some((c.get(0)?.as_f64()?, c.get(1)?.as_f64()?)))
        {
            windows.push((
                "mark".into(),
                Rect::around(m, mark_half),
                "the first alignment mark of this face and its keep-out".into(),
            ));
        }
        // Overview extents: the die and every mark's keep-out.
        let mut ext = layout
            .and_then(|l| l.get("die_dbu"))
            .and_then(|d| Some((d.get(0)?.as_f64()?, d.get(1)?.as_f64()?)))
            .map(|(w, hh)| Rect {
                x0: centre.0 - w / 2.0,
                y0: centre.1 - hh / 2.0,
                x1: centre.0 + w / 2.0,
                y1: centre.1 + hh / 2.0,
            });
        if let Some(l) = layout {
            for m in arr(&l["marks"], marks_key) {
                if let (Some(x), Some(y)) = (
                    m.get(0).and_then(|v| v.as_f64()),
                    m.get(1).and_then(|v| v.as_f64()),
                ) {
                    let r = Rect::around((x, y), mark_half);
                    ext = Some(ext.map_or(r, |e| e.union(&r)));
                }
            }
        }
        let post_layer = lay.iter().find(|(n, _)| n == "posts").map(|x| x.1);
        let acc = walk(&h, ext, post_layer, &windows, opts);
        let ext = ext
            .or_else(|| bbox(&acc.others))
            .unwrap_or(Rect::around(centre, half));
        let name_of = |l: (i16, i16)| {
            lay.iter()
                .find(|x| x.1 == l)
                .map_or(format!("{}/{}", l.0, l.1), |x| x.0.clone())
        };
        // Overview.
        let svg = overview_svg(
            &acc,
            ext,
            um,
            opts.density_bins,
            &windows,
            &name_of,
            &format!("{face} face: overview"),
        );
        out.push(Ok((
            Image::Svg(svg),
            format!("Mask {face} face: overview"),
            format!(
                "The whole die as written in {file}, axes in um: {} polygons other than posts drawn as they are (colours by layer: {}); {}the zoom windows below outlined in black.{}",
                acc.others.len(),
                legend(&acc.others, &name_of),
                if acc.posts > 0 { format!("the {} posts as a density image (posts per bin, colour bar); ", acc.posts) } else { String::new() },
                if acc.others_over > 0 { format!(" {} further polygons past the cap of {} are not drawn.", acc.others_over, opts.max_polygons) } else { String::new() }
            ),
            format!("{file} (read and drawn by the report)"),
        )));
        for (k, (wname, r, what)) in windows.iter().enumerate() {
            let polys = &acc.windows[k];
            let svg = zoom_svg(polys, *r, um, &name_of, &format!("{face} face: {wname}"));
            out.push(Ok((
                Image::Svg(svg),
                format!("Mask {face} face: {wname} zoom"),
                format!(
                    "{what}; a {:.1} x {:.1} um window at ({:.2}, {:.2}) um, every polygon of {file} that reaches it drawn as written ({} polygons{}).",
                    (r.x1 - r.x0) * um,
                    (r.y1 - r.y0) * um,
                    0.5 * (r.x0 + r.x1) * um,
                    0.5 * (r.y0 + r.y1) * um,
                    polys.len(),
                    if acc.window_over[k] > 0 { format!(", {} more past the cap not drawn", acc.window_over[k]) } else { String::new() }
                ),
                format!("{file} (read and drawn by the report)"),
            )));
        }
    }
    out
}

fn bbox(polys: &[Poly]) -> Option<Rect> {
    let mut r: Option<Rect> = None;
    for (_, v) in polys {
        for &(x, y) in v {
            let p = Rect {
                x0: x,
                y0: y,
                x1: x,
                y1: y,
            };
            r = Some(r.map_or(p, |q| q.union(&p)));
        }
    }
    r
}

fn poly_rect(v: &[(f64, f64)]) -> Rect {
    let mut r = Rect {
        x0: f64::INFINITY,
        y0: f64::INFINITY,
        x1: f64::NEG_INFINITY,
        y1: f64::NEG_INFINITY,
    };
    for &(x, y) in v {
        r = r.union(&Rect {
            x0: x,
            y0: y,
            x1: x,
            y1: y,
        });
    }
    r
}

/// One walk: post density over `ext`, every non-post polygon, the polygons reaching each window.
fn walk(
    h: &Hierarchy,
    ext: Option<Rect>,
    post_layer: Option<(i16, i16)>,
    windows: &[(String, Rect, String)],
    opts: &MaskViewOptions,
) -> Acc {
    let n = opts.density_bins.max(1);
    let make = || Acc {
        density: if ext.is_some() {
            vec![0; n * n]
        } else {
            Vec::new()
        },
        posts: 0,
        windows: vec![Vec::new(); windows.len()],
        window_over: vec![0; windows.len()],
        others: Vec::new(),
        others_over: 0,
    };
    let cap = opts.max_polygons;
    let visit = |a: &mut Acc, p: &Placement| {
        let poly = &h.lib.cells[p.cell].polygons[p.poly];
        let layer = (poly.layer, poly.datatype);
        let Some(&first) = poly.points.first() else {
            return;
        };
        let is_post = Some(layer) == post_layer;
        let pts = || -> Vec<(f64, f64)> {
            poly.points
                .iter()
                .map(|&(x, y)| p.xf.apply((x as f64, y as f64)))
                .collect()
        };
        if is_post {
            a.posts += 1;
            let (x, y) = p.xf.apply((first.0 as f64, first.1 as f64));
            if let Some(e) = ext {
                let i = ((x - e.x0) / (e.x1 - e.x0) * n as f64).floor();
                let j = ((y - e.y0) / (e.y1 - e.y0) * n as f64).floor();
                if i >= 0.0 && j >= 0.0 && (i as usize) < n && (j as usize) < n {
                    a.density[j as usize * n + i as usize] += 1;
                }
            }
            // A post reaches at most a pitch from its first vertex: test the anchor with a margin.
            for (k, (_, r, _)) in windows.iter().enumerate() {
                let m = 0.1 * (r.x1 - r.x0);
                let pr = Rect {
                    x0: x - m,
                    y0: y - m,
                    x1: x + m,
                    y1: y + m,
                };
                if r.hits(&pr) {
                    if a.windows[k].len() < cap {
                        let v = pts();
                        if r.hits(&poly_rect(&v)) {
                            a.windows[k].push((layer, v));
                        }
                    } else {
                        a.window_over[k] += 1;
                    }
                }
            }
        } else {
            let v = pts();
            let pr = poly_rect(&v);
            for (k, (_, r, _)) in windows.iter().enumerate() {
                if r.hits(&pr) {
                    if a.windows[k].len() < cap {
                        a.windows[k].push((layer, v.clone()));
                    } else {
                        a.window_over[k] += 1;
                    }
                }
            }
            if a.others.len() < cap {
                a.others.push((layer, v));
            } else {
                a.others_over += 1;
            }
        }
    };
    let merge = |mut a: Acc, b: Acc| {
        for (x, y) in a.density.iter_mut().zip(&b.density) {
            *x += y;
        }
        if a.density.is_empty() {
            a.density = b.density;
        }
        a.posts += b.posts;
        for (k, w) in b.windows.into_iter().enumerate() {
            a.windows[k].extend(w);
            a.window_over[k] += b.window_over[k];
        }
        a.others.extend(b.others);
        a.others_over += b.others_over;
        a
    };
    let mut acc = h.walk(&opts.walk, make, visit, merge);
    // The threads' order is not fixed: sort, so the same file gives the same figure.
    let key = |a: &Poly, b: &Poly| {
        a.0.cmp(&b.0).then_with(|| {
            a.1.iter()
                .zip(&b.1)
                .map(|(p, q)| p.0.total_cmp(&q.0).then(p.1.total_cmp(&q.1)))
                .find(|o| o.is_ne())
                .unwrap_or(a.1.len().cmp(&b.1.len()))
        })
    };
    acc.others.sort_by(key);
    for w in &mut acc.windows {
        w.sort_by(key);
    }
    acc
}

fn legend(polys: &[Poly], name_of: &dyn Fn((i16, i16)) -> String) -> String {
    let mut names: Vec<(i16, i16)> = polys.iter().map(|p| p.0).collect();
    names.sort();
    names.dedup();
    names
        .iter()
        .map(|&l| {
            let n = name_of(l);
            let (fill, stroke) = colour(&n);
            format!("{n} {}", if fill != "none" { fill } else { stroke })
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The drawing frame: a square plot area of `S` px with margins for the axes.
const S: f64 = 640.0;
const ML: f64 = 80.0;
const MT: f64 = 40.0;
const MB: f64 = 60.0;
const MR: f64 = 130.0;

struct Frame {
    r: Rect,
    scale: f64,
}

impl Frame {
    fn new(r: Rect) -> Frame {
        let span = (r.x1 - r.x0).max(r.y1 - r.y0).max(1e-9);
        let cx = 0.5 * (r.x0 + r.x1);
        let cy = 0.5 * (r.y0 + r.y1);
        Frame {
            r: Rect::around((cx, cy), span / 2.0),
            scale: S / span,
        }
    }
    fn px(&self, p: (f64, f64)) -> (f64, f64) {
        (
            ML + (p.0 - self.r.x0) * self.scale,
            MT + (self.r.y1 - p.1) * self.scale,
        )
    }
}

fn header(title: &str) -> String {
    let w = ML + S + MR;
    let h = MT + S + MB;
    format!(
        "<svg width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" xmlns=\"http://www.w3.org/2000/svg\" font-family=\"sans-serif\"><rect x=\"0\" y=\"0\" width=\"{w}\" height=\"{h}\" fill=\"#ffffff\"/><text x=\"{}\" y=\"24\" text-anchor=\"middle\" font-size=\"18\">{}</text>",
        ML + S / 2.0,
        super::page::esc(title)
    )
}

/// Axes in um around the plot area.
fn axes(fr: &Frame, um: f64) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "<rect x=\"{ML}\" y=\"{MT}\" width=\"{S}\" height=\"{S}\" fill=\"none\" stroke=\"#000\"/>"
    );
    let (x0, x1, y0, y1) = (fr.r.x0 * um, fr.r.x1 * um, fr.r.y0 * um, fr.r.y1 * um);
    let step = crate::plot::map::tick_step(x1 - x0);
    let digits = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    let mut t = (x0 / step).ceil() * step;
    while t <= x1 + 1e-9 * step {
        let (px, _) = fr.px((t / um, 0.0));
        let _ = write!(s, "<line x1=\"{px:.2}\" y1=\"{}\" x2=\"{px:.2}\" y2=\"{}\" stroke=\"#000\"/><text x=\"{px:.2}\" y=\"{}\" text-anchor=\"middle\" font-size=\"13\">{}</text>", MT + S, MT + S + 6.0, MT + S + 22.0, super::page::num(Some(t), digits));
        t += step;
    }
    let mut t = (y0 / step).ceil() * step;
    while t <= y1 + 1e-9 * step {
        let (_, py) = fr.px((0.0, t / um));
        let _ = write!(s, "<line x1=\"{}\" y1=\"{py:.2}\" x2=\"{ML}\" y2=\"{py:.2}\" stroke=\"#000\"/><text x=\"{}\" y=\"{:.2}\" text-anchor=\"end\" font-size=\"13\">{}</text>", ML - 6.0, ML - 9.0, py + 4.0, super::page::num(Some(t), digits));
        t += step;
    }
    let _ = write!(s, "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" font-size=\"14\">x (um)</text><text x=\"18\" y=\"{}\" text-anchor=\"middle\" font-size=\"14\" transform=\"rotate(-90 18 {})\">y (um)</text>", ML + S / 2.0, MT + S + 48.0, MT + S / 2.0, MT + S / 2.0);
    s
}

fn path(fr: &Frame, v: &[(f64, f64)]) -> String {
    let mut d = String::new();
    for (i, &p) in v.iter().enumerate() {
        let (x, y) = fr.px(p);
        let _ = write!(d, "{}{x:.2} {y:.2}", if i == 0 { "M" } else { "L" });
    }
    d.push('Z');
    d
}

fn polys_svg(fr: &Frame, polys: &[Poly], name_of: &dyn Fn((i16, i16)) -> String) -> String {
    let mut s = format!("<svg x=\"{ML}\" y=\"{MT}\" width=\"{S}\" height=\"{S}\" viewBox=\"{ML} {MT} {S} {S}\" overflow=\"hidden\">");
    for (l, v) in polys {
        let (fill, stroke) = colour(&name_of(*l));
        let _ = write!(
            s,
            "<path d=\"{}\" fill=\"{fill}\" stroke=\"{stroke}\" fill-opacity=\"0.85\"/>",
            path(fr, v)
        );
    }
    s.push_str("</svg>");
    s
}

fn legend_svg(polys: &[Poly], name_of: &dyn Fn((i16, i16)) -> String, y0: f64) -> String {
    let mut names: Vec<(i16, i16)> = polys.iter().map(|p| p.0).collect();
    names.sort();
    names.dedup();
    let mut s = String::new();
    for (k, &l) in names.iter().enumerate() {
        let n = name_of(l);
        let (fill, stroke) = colour(&n);
        let y = y0 + 22.0 * k as f64;
        let _ = write!(s, "<rect x=\"{}\" y=\"{y}\" width=\"14\" height=\"14\" fill=\"{fill}\" stroke=\"{}\"/><text x=\"{}\" y=\"{}\" font-size=\"13\">{}</text>", ML + S + 12.0, if stroke == "none" { "#000" } else { stroke }, ML + S + 32.0, y + 12.0, super::page::esc(&n));
    }
    s
}

/// A zoom: every polygon drawn.
fn zoom_svg(
    polys: &[Poly],
    r: Rect,
    um: f64,
    name_of: &dyn Fn((i16, i16)) -> String,
    title: &str,
) -> String {
    let fr = Frame::new(r);
    let mut s = header(title);
    s.push_str(&polys_svg(&fr, polys, name_of));
    s.push_str(&axes(&fr, um));
    s.push_str(&legend_svg(polys, name_of, MT));
    s.push_str("</svg>");
    s
}

/// The overview: post density as an embedded image with a colour bar, polygons on top.
fn overview_svg(
    acc: &Acc,
    ext: Rect,
    um: f64,
    n: usize,
    windows: &[(String, Rect, String)],
    name_of: &dyn Fn((i16, i16)) -> String,
    title: &str,
) -> String {
    let fr = Frame::new(ext);
    let mut s = header(title);
    let max = acc.density.iter().copied().max().unwrap_or(0);
    if max > 0 && !acc.density.is_empty() {
        // White to dark blue, linear in posts per bin; row 0 of the image is the top (max y).
        let shade = |c: u32| -> [u8; 3] {
            let t = c as f64 / max as f64;
            [
                (255.0 - t * (255.0 - 31.0)) as u8,
                (255.0 - t * (255.0 - 78.0)) as u8,
                (255.0 - t * (255.0 - 121.0)) as u8,
            ]
        };
        let mut rgb = vec![0u8; n * n * 3];
        for j in 0..n {
            for i in 0..n {
                let c = acc.density[(n - 1 - j) * n + i];
                rgb[(j * n + i) * 3..(j * n + i) * 3 + 3].copy_from_slice(&shade(c));
            }
        }
        let mut png = Vec::new();
        if image::codecs::png::PngEncoder::new(&mut png)
            .write_image(&rgb, n as u32, n as u32, image::ExtendedColorType::Rgb8)
            .is_ok()
        {
            let (x, y) = fr.px((ext.x0, ext.y1));
            let w = (ext.x1 - ext.x0) * fr.scale;
            let hh = (ext.y1 - ext.y0) * fr.scale;
            let _ = write!(s, "<image x=\"{x:.2}\" y=\"{y:.2}\" width=\"{w:.2}\" height=\"{hh:.2}\" preserveAspectRatio=\"none\" style=\"image-rendering:pixelated\" href=\"data:image/png;base64,{}\"/>", base64::engine::general_purpose::STANDARD.encode(&png));
        }
        // Colour bar.
        let (bx, by, bh) = (ML + S + 20.0, MT + 200.0, 300.0);
        let _ = write!(s, "<defs><linearGradient id=\"density-bar\" x1=\"0\" y1=\"1\" x2=\"0\" y2=\"0\"><stop offset=\"0\" stop-color=\"#ffffff\"/><stop offset=\"1\" stop-color=\"#1f4e79\"/></linearGradient></defs><rect x=\"{bx}\" y=\"{by}\" width=\"18\" height=\"{bh}\" fill=\"url(#density-bar)\" stroke=\"#000\"/><text x=\"{}\" y=\"{}\" font-size=\"12\">{max}</text><text x=\"{}\" y=\"{}\" font-size=\"12\">0</text><text x=\"{bx}\" y=\"{}\" font-size=\"12\">posts per</text><text x=\"{bx}\" y=\"{}\" font-size=\"12\">{:.1} um bin</text>", bx + 22.0, by + 10.0, bx + 22.0, by + bh, by - 22.0, by - 8.0, (ext.x1 - ext.x0) * um / n as f64);
    }
    s.push_str(&polys_svg(&fr, &acc.others, name_of));
    for (name, r, _) in windows {
        let (x, y) = fr.px((r.x0, r.y1));
        let w = ((r.x1 - r.x0) * fr.scale).max(4.0);
        let hh = ((r.y1 - r.y0) * fr.scale).max(4.0);
        let _ = write!(s, "<rect x=\"{x:.2}\" y=\"{y:.2}\" width=\"{w:.2}\" height=\"{hh:.2}\" fill=\"none\" stroke=\"#000\" stroke-width=\"2\"/><text x=\"{:.2}\" y=\"{:.2}\" font-size=\"12\">{}</text>", x + w + 3.0, y + 10.0, super::page::esc(name));
    }
    s.push_str(&axes(&fr, um));
    s.push_str(&legend_svg(&acc.others, name_of, MT));
    s.push_str("</svg>");
    s
}
