//! The HTML primitives of the report: escaping, the page shell and its stylesheet, tables,
//! and figures (an SVG inlined, a PNG as a base64 data URI), each with its definition beside
//! it. No JavaScript: the page is plain HTML and CSS.

use base64::Engine as _;
use std::fmt::Write as _;
use std::path::Path;

pub use crate::plot::escape as esc;

/// A number for a table: `digits` decimals, `-` for NaN or absent, no `-0`.
pub fn num(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => {
            let s = format!("{x:.digits$}");
            if s.trim_start_matches('-')
                .chars()
                .all(|c| c == '0' || c == '.')
            {
                s.trim_start_matches('-').to_string()
            } else {
                s
            }
        }
        _ => "-".to_string(),
    }
}

/// The stylesheet: one column, figures beside their definitions, status colours.
pub const CSS: &str = "body{font-family:sans-serif;margin:0 auto;max-width:1240px;padding:0 16px 48px;color:#222;line-height:1.4}
h1{margin:16px 0 4px}h2{border-bottom:2px solid #345;padding-top:12px;margin-top:28px}h3{margin:18px 0 6px}
table{border-collapse:collapse;margin:8px 0;font-size:14px}td,th{border:1px solid #bbb;padding:3px 8px;text-align:left;vertical-align:top}
th{background:#eef2f6}td.n{text-align:right;font-variant-numeric:tabular-nums}
.pass{background:#d8f3dc;font-weight:bold}.fail{background:#ffd6d6;font-weight:bold}.info{background:#eef2f6}.notrun{background:#fff3c4}
figure{display:flex;gap:16px;align-items:flex-start;margin:12px 0;border-top:1px solid #ddd;padding-top:8px}
figure .img{flex:0 1 760px;min-width:0}figure .img svg,figure .img img{max-width:100%;height:auto;display:block}
figcaption{flex:1 1 300px;font-size:14px}figcaption b{display:block;margin-bottom:4px}
.grid{display:flex;flex-wrap:wrap;gap:8px}.grid figure{display:block;flex:0 0 300px;border:0}.grid figure .img{width:300px}.grid figure .img img{width:100%;image-rendering:pixelated}
pre{background:#f6f8fa;padding:8px;overflow-x:auto;font-size:12px}nav a{margin-right:12px}code{font-size:13px}
.missing{background:#fff3c4;padding:6px 10px;margin:8px 0}";

/// Where a figure's image comes from.
pub enum Image {
    /// SVG markup, inlined.
    Svg(String),
    /// PNG bytes, embedded as a data URI.
    Png(Vec<u8>),
}

/// The body of one figure: inline SVG or `<img>` with a data URI.
pub fn image_html(img: &Image, alt: &str) -> String {
    match img {
        Image::Svg(s) => strip_prolog(s).to_string(),
        Image::Png(bytes) => format!(
            "<img alt=\"{}\" src=\"data:image/png;base64,{}\">",
            esc(alt),
            base64::engine::general_purpose::STANDARD.encode(bytes)
        ),
    }
}

/// SVG markup without an XML declaration or doctype (not allowed inline in HTML).
fn strip_prolog(s: &str) -> &str {
    match s.find("<svg") {
        Some(i) => &s[i..],
        None => s,
    }
}

/// A figure with its title and definition beside it.
pub fn figure(img: &Image, title: &str, definition: &str, source: &str) -> String {
    format!(
        "<figure><div class=\"img\">{}</div><figcaption><b>{}</b>{}<br><small>source: <code>{}</code></small></figcaption></figure>\n",
        image_html(img, title),
        esc(title),
        esc(definition),
        esc(source)
    )
}

/// A "not run" box for an output that is absent.
pub fn missing(what: &str, why: &str) -> String {
    format!(
        "<p class=\"missing\"><b>not run:</b> {} ({})</p>\n",
        esc(what),
        esc(why)
    )
}

/// Read a figure written by a stage: `<stem>.svg` if present, else `<stem>.png` (PNGs above
/// `max_png_bytes` are not embedded). `Err(reason)` when neither can be used.
pub fn load_figure(
    dir: &Path,
    stem: &str,
    max_png_bytes: u64,
) -> std::result::Result<(Image, String), String> {
    let svg = dir.join(format!("{stem}.svg"));
    if let Ok(t) = std::fs::read_to_string(&svg) {
        if t.contains("<svg") {
            return Ok((Image::Svg(t), format!("{stem}.svg")));
        }
    }
    let png = dir.join(format!("{stem}.png"));
    match std::fs::metadata(&png) {
        Ok(m) if m.len() > max_png_bytes => Err(format!(
            "{stem}.png is {} bytes, over the embedding limit of {max_png_bytes}",
            m.len()
        )),
        Ok(_) => match std::fs::read(&png) {
            Ok(b) if b.starts_with(b"\x89PNG") => Ok((Image::Png(b), format!("{stem}.png"))),
            Ok(_) => Err(format!("{stem}.png is not a PNG")),
            Err(e) => Err(format!("{stem}.png: {e}")),
        },
        Err(_) => Err(format!("no {stem}.svg or {stem}.png")),
    }
}

/// A table from a header and rows of already-escaped cells (`(class, html)`).
pub fn table(header: &[&str], rows: &[Vec<(String, String)>]) -> String {
    let mut s = String::from("<table><tr>");
    for h in header {
        let _ = write!(s, "<th>{}</th>", esc(h));
    }
    s.push_str("</tr>\n");
    for r in rows {
        s.push_str("<tr>");
        for (class, html) in r {
            if class.is_empty() {
                let _ = write!(s, "<td>{html}</td>");
            } else {
                let _ = write!(s, "<td class=\"{class}\">{html}</td>");
            }
        }
        s.push_str("</tr>\n");
    }
    s.push_str("</table>\n");
    s
}

/// A plain text cell.
pub fn cell(text: &str) -> (String, String) {
    (String::new(), esc(text))
}

/// A right-aligned number cell.
pub fn ncell(text: String) -> (String, String) {
    ("n".to_string(), esc(&text))
}
