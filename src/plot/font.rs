//! Font registration for plot text. plotters (feature `ab_glyph`) needs a TrueType font
//! registered once per process; we look for one at `$METAFAB_FONT`, then at the usual
//! DejaVu/Liberation locations, and fail with a clear message if none exists.

use crate::error::{Error, Result};
use plotters::style::FontStyle;
use std::sync::OnceLock;

const CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

static REGISTERED: OnceLock<std::result::Result<(), String>> = OnceLock::new();

/// Register a sans-serif font with plotters (once per process).
pub fn ensure_font() -> Result<()> {
    REGISTERED
        .get_or_init(|| {
            let env = std::env::var("METAFAB_FONT").ok();
            let paths = env.iter().map(String::as_str).chain(CANDIDATES.iter().copied());
            for p in paths {
                if let Ok(bytes) = std::fs::read(p) {
                    // plotters keeps a 'static reference: the font lives for the whole process.
                    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                    for family in ["sans-serif", "serif", "monospace"] {
                        plotters::style::register_font(family, FontStyle::Normal, bytes)
                            .map_err(|_| format!("{p}: not a usable TrueType font"))?;
                        plotters::style::register_font(family, FontStyle::Bold, bytes)
                            .map_err(|_| format!("{p}: not a usable TrueType font"))?;
                    }
                    return Ok(());
                }
            }
            Err("no TrueType font for plot labels: set METAFAB_FONT to a .ttf file or install fonts-dejavu-core".to_string())
        })
        .clone()
        .map_err(|m| Error::numerical("plot", m))
}
