//! Helpers every input parser shares (recipes, `rules.toml`, stage options): a TOML error
//! turned into one line naming the file and the dotted key, and a range check of a key.

use crate::error::{Error, Result};
use std::path::Path;

/// Turn a TOML/serde error into a one-line input error: the line, the dotted key where it can
/// be recovered from the span (`[section]` header plus the key text), and the message.
pub fn toml_error(text: &str, path: &Path, e: &toml::de::Error) -> Error {
    let key = match e.span() {
        Some(span) => {
            let start = span.start.min(text.len());
            let line_no = text[..start].matches('\n').count() + 1;
            let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
            let line = text[line_start..].lines().next().unwrap_or("").trim();
            let header = |l: &str| {
                let l = l.trim();
                (l.starts_with('[') && !l.starts_with("[["))
                    .then(|| l.trim_matches(['[', ']']).trim().to_string())
            };
            if let Some(h) = header(line) {
                format!("line {line_no}: in [{h}]")
            } else {
                let section = text[..line_start].lines().rev().find_map(header);
                let key = line.split('=').next().unwrap_or("").trim();
                let key = if line.contains('=') && !key.is_empty() {
                    key
                } else {
                    ""
                };
                match (section, key) {
                    (Some(s), k) if !k.is_empty() => format!("line {line_no}: key `{s}.{k}`"),
                    (None, k) if !k.is_empty() => format!("line {line_no}: key `{k}`"),
                    (Some(s), _) => format!("line {line_no}: in [{s}]"),
                    (None, _) => format!("line {line_no}"),
                }
            }
        }
        None => "recipe".to_string(),
    };
    let message = e.message().replace('\n', " ");
    Error::input(path, key, message.trim().to_string())
}

/// Check `lo <= v <= hi` (or the open variants) for a recipe key.
pub fn check_range(file: &Path, key: &str, v: f64, lo: f64, hi: f64, allowed: &str) -> Result<()> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(Error::input(
            file,
            key,
            format!("{v} is out of range (allowed: {allowed})"),
        ))
    }
}
