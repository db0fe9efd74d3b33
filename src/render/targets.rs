//! Test targets drawn by area coverage, and the photographs shipped with metafab.
//!
//! # USAF 1951 (`builtin:usaf`)
//!
//! Element E (1 to 6) of group G has lp/mm = 2^(G + (E - 1) / 6) and bars of width
//! 1 / (2 lp/mm) mm, 5 widths long; each element is three vertical bars (resolving along x)
//! and, 2 widths to their right, three horizontal bars (resolving along y), bars and gaps one
//! width. White bars (1.0) on black (0.0), as a back-lit chrome-on-glass negative target.
//!
//! The render's scene has no size of its own, so the target is drawn in scene pixels: on a
//! scene `n` pixels wide, element (G, E) has bar width `n / (40 * 2^(G + (E - 1) / 6))` pixels
//! ([`usaf_bar_px`]), i.e. the chart is drawn at [`USAF_NATIVE_WIDTH_MM`] = 20 mm across the
//! scene. Groups are drawn from [`USAF_FIRST_GROUP`] = 0 (bar width n / 40 pixels) up to the
//! last group whose element 6 still has a bar at least one pixel wide (a period of two pixels,
//! the scene's Nyquist limit): groups 0 to 2 at 512 pixels, 0 to 3 at 1024. Each pixel holds
//! the fraction of its area the bars cover (exact for axis-aligned rectangles), so widths are
//! not rounded to pixels.
//!
//! On the object: a flat scene `--size-mm W` puts element (G, E) at
//! 2^(G + (E - 1) / 6) x 20 / W lp/mm (the chart's own labels at W = 20 mm); an angular scene
//! of full width F deg puts it at n / (2 w F) cycles per degree, w its bar width in pixels.
//!
//! # Photographs (`photo:NAME`)
//!
//! [`PHOTOS`], compiled into the binary (no path to the build tree at run time); sources and
//! licences in `layouts/scenes/SOURCES.md`.

use crate::error::{Error, Result};

/// The chart's width across the scene at which the groups carry their USAF labels (mm).
pub const USAF_NATIVE_WIDTH_MM: f64 = 20.0;

/// The first (coarsest) group drawn.
pub const USAF_FIRST_GROUP: i32 = 0;

/// Line pairs per mm of element `element` (1 to 6) of group `group`.
pub fn usaf_lp_per_mm(group: i32, element: u32) -> f64 {
    2f64.powf(group as f64 + (element as f64 - 1.0) / 6.0)
}

/// Bar width (scene pixels) of element (`group`, `element`) on a scene `n` pixels wide.
pub fn usaf_bar_px(n: usize, group: i32, element: u32) -> f64 {
    let px_per_mm = n as f64 / USAF_NATIVE_WIDTH_MM;
    px_per_mm / (2.0 * usaf_lp_per_mm(group, element))
}

/// One element as drawn: its vertical bars' set has its top-left corner at (`x_px`, `y_px`)
/// (scene pixels, x right, y down); the horizontal set starts at `x_px + 7 bar_px`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UsafElement {
    pub group: i32,
    pub element: u32,
    pub x_px: f64,
    pub y_px: f64,
    pub bar_px: f64,
}

/// The elements drawn on a scene `n` pixels wide: one column per group, coarsest on the left,
/// elements 1 to 6 downwards, 2 element-1 widths between elements and between columns; the
/// whole chart centred.
pub fn usaf_layout(n: usize) -> Result<Vec<UsafElement>> {
    let mut groups = Vec::new();
    let mut g = USAF_FIRST_GROUP;
    while usaf_bar_px(n, g, 6) >= 1.0 {
        groups.push(g);
        g += 1;
    }
    if groups.is_empty() {
        let min = (USAF_NATIVE_WIDTH_MM * 2.0 * usaf_lp_per_mm(USAF_FIRST_GROUP, 6)).ceil();
        return Err(Error::input(
            "--scene-pixels",
            n.to_string(),
            format!("builtin:usaf needs at least {min} pixels for group {USAF_FIRST_GROUP} element 6 to have bars a pixel wide (allowed: {min} to 8192)"),
        ));
    }
    let w1 = |g: i32| usaf_bar_px(n, g, 1);
    let width: f64 = groups.iter().map(|&g| 12.0 * w1(g)).sum::<f64>()
        + groups[..groups.len() - 1]
            .iter()
            .map(|&g| 2.0 * w1(g))
            .sum::<f64>();
    let column_height =
        |g: i32| -> f64 { (1..=6).map(|e| 5.0 * usaf_bar_px(n, g, e)).sum::<f64>() + 10.0 * w1(g) };
    let height = column_height(groups[0]);
    let (ox, oy) = (0.5 * (n as f64 - width), 0.5 * (n as f64 - height));
    let mut out = Vec::new();
    let mut x = ox;
    for &g in &groups {
        let mut y = oy;
        for e in 1..=6 {
            let w = usaf_bar_px(n, g, e);
            out.push(UsafElement {
                group: g,
                element: e,
                x_px: x,
                y_px: y,
                bar_px: w,
            });
            y += 5.0 * w + 2.0 * w1(g);
        }
        x += 14.0 * w1(g);
    }
    Ok(out)
}

/// The USAF target on `n x n` pixels, row-major, grey.
pub fn usaf(n: usize) -> Result<Vec<f32>> {
    let mut img = vec![0.0f64; n * n];
    for el in usaf_layout(n)? {
        let (x, y, w) = (el.x_px, el.y_px, el.bar_px);
        for j in 0..3 {
            let o = 2.0 * j as f64 * w;
            // Vertical bar j, then horizontal bar j.
            fill(&mut img, n, [x + o, x + o + w], [y, y + 5.0 * w]);
            fill(&mut img, n, [x + 7.0 * w, x + 12.0 * w], [y + o, y + o + w]);
        }
    }
    Ok(img.into_iter().map(|v| v.min(1.0) as f32).collect())
}

/// Add the area of the rectangle `xs` x `ys` (pixels) each pixel of `img` covers.
fn fill(img: &mut [f64], n: usize, xs: [f64; 2], ys: [f64; 2]) {
    let overlap = |a: f64, b: f64, i: usize| (b.min(i as f64 + 1.0) - a.max(i as f64)).max(0.0);
    let range = |a: f64, b: f64| (a.floor().max(0.0) as usize)..(b.ceil().min(n as f64) as usize);
    for py in range(ys[0], ys[1]) {
        let fy = overlap(ys[0], ys[1], py);
        for px in range(xs[0], xs[1]) {
            img[py * n + px] += fy * overlap(xs[0], xs[1], px);
        }
    }
}

/// The photographs shipped with metafab (`--scene photo:NAME`).
pub const PHOTOS: [&str; 1] = ["astronaut"];

/// The PNG bytes of photograph `name` (one of [`PHOTOS`]).
pub fn photo(name: &str) -> Result<&'static [u8]> {
    match name {
        // NASA portrait of Eileen Collins, public domain, 256 x 256 (layouts/scenes/SOURCES.md).
        "astronaut" => Ok(include_bytes!("../../layouts/scenes/astronaut.png")),
        _ => Err(Error::input(
            "--scene",
            format!("photo:{name}"),
            format!("unknown photograph (allowed: {})", PHOTOS.join(", ")),
        )),
    }
}
