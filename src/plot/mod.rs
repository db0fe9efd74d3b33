//! Plots for reports: every figure is written as PNG and SVG with the same content, through
//! plotters. This module owns font registration and the common chart shapes; stages build
//! their figures by implementing [`Drawable`] and calling [`draw_both`].

mod font;
mod line;
pub mod map;

pub use font::ensure_font;
pub use line::{line_chart, line_chart_svg, Series, SeriesStyle};

use crate::error::{Error, Result};
use image::ImageEncoder;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Something that can draw itself on any plotters backend.
pub trait Drawable {
    /// Draw on `area`.
    fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<()>;
}

/// Render `d` to `<stem>.png` and `<stem>.svg` (atomically) and return both paths.
pub fn draw_both(
    stem: impl AsRef<Path>,
    size: (u32, u32),
    d: &impl Drawable,
) -> Result<Vec<PathBuf>> {
    ensure_font()?;
    let stem = stem.as_ref();
    if let Some(parent) = stem.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    }
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let area = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        area.fill(&WHITE).map_err(plot_err)?;
        d.draw(&area)?;
        area.present().map_err(plot_err)?;
    }
    let mut png_bytes = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png_bytes)
        .write_image(&rgb, size.0, size.1, image::ExtendedColorType::Rgb8)
        .map_err(|e| Error::io(&png, std::io::Error::other(e)))?;
    crate::io::write_atomic(&png, &png_bytes)?;
    let mut svg_text = String::new();
    {
        let area = SVGBackend::with_string(&mut svg_text, size).into_drawing_area();
        area.fill(&WHITE).map_err(plot_err)?;
        d.draw(&area)?;
        area.present().map_err(plot_err)?;
    }
    crate::io::write_atomic(&svg, svg_text.as_bytes())?;
    Ok(vec![png, svg])
}

/// Render `d` to SVG text in memory (what [`draw_both`] writes as `<stem>.svg`).
pub fn draw_svg(size: (u32, u32), d: &impl Drawable) -> Result<String> {
    ensure_font()?;
    let mut svg_text = String::new();
    {
        let area = SVGBackend::with_string(&mut svg_text, size).into_drawing_area();
        area.fill(&WHITE).map_err(plot_err)?;
        d.draw(&area)?;
        area.present().map_err(plot_err)?;
    }
    Ok(svg_text)
}

/// Escape text for XML / HTML element content and attribute values (the maps' SVG, the
/// report's page).
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            _ => o.push(c),
        }
    }
    o
}

/// Map a plotters error into the crate error.
pub fn plot_err<E: std::fmt::Display>(e: E) -> Error {
    Error::numerical("plot", e.to_string())
}
