//! Reader for the subset of the refractiveindex.info YAML format used in `pdk/materials/`:
//! `tabulated nk` blocks (rows `wavelength n k`) and `formula 1` (Sellmeier) entries. Anything
//! else is a clear error naming the file and the line.

use super::{Material, NkTable, Sellmeier};
use crate::error::{Error, Result};
use std::path::Path;

/// Load a refractiveindex.info YAML file.
pub fn load_yml(path: impl AsRef<Path>) -> Result<Material> {
    let path = path.as_ref();
    let text = crate::io::read_text(path)?;
    parse_yml(&text).map_err(|(line, msg)| Error::input(path, format!("line {line}"), msg))
}

/// Parse a refractiveindex.info YAML text; errors name `label` (a file or the built-in copy).
pub fn parse_yml_named(text: &str, label: &str) -> Result<Material> {
    parse_yml(text).map_err(|(line, msg)| Error::input(label, format!("line {line}"), msg))
}

fn parse_yml(text: &str) -> std::result::Result<Material, (usize, String)> {
    let mut kind: Option<(usize, String)> = None;
    let mut rows = Vec::new();
    let mut in_data = false;
    let mut coefficients: Option<(usize, Vec<f64>)> = None;
    let mut range: Option<(f64, f64)> = None;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        let lineno = i + 1;
        if let Some(t) = line.strip_prefix("- type:") {
            if kind.is_some() {
                return Err((lineno, "more than one DATA entry is not supported".into()));
            }
            kind = Some((lineno, t.trim().to_string()));
            in_data = false;
            continue;
        }
        if line.starts_with("data: |") {
            in_data = true;
            continue;
        }
        if in_data {
            let nums: Vec<&str> = line.split_whitespace().collect();
            if nums.len() == 3 {
                let parse = |s: &str| {
                    s.parse::<f64>()
                        .map_err(|_| (lineno, format!("`{s}` is not a number")))
                };
                rows.push((parse(nums[0])?, parse(nums[1])?, parse(nums[2])?));
                continue;
            }
            in_data = false;
        }
        if let Some(c) = line.strip_prefix("coefficients:") {
            let v: std::result::Result<Vec<f64>, _> =
                c.split_whitespace().map(str::parse::<f64>).collect();
            let v = v.map_err(|_| (lineno, "coefficients must be numbers".to_string()))?;
            coefficients = Some((lineno, v));
        }
        if let Some(r) = line.strip_prefix("wavelength_range:") {
            let v: Vec<f64> = r
                .split_whitespace()
                .filter_map(|s| s.parse().ok())
                .collect();
            if v.len() != 2 {
                return Err((lineno, "wavelength_range needs two numbers".into()));
            }
            range = Some((v[0], v[1]));
        }
    }
    let (kline, kind) = kind.ok_or((1, "no DATA entry with a `type`".to_string()))?;
    match kind.as_str() {
        "tabulated nk" => NkTable::new(rows)
            .map(Material::Table)
            .ok_or((kline, "a tabulated nk block needs at least two rows".into())),
        "formula 1" => {
            let (cline, c) =
                coefficients.ok_or((kline, "formula 1 without coefficients".into()))?;
            if c.len() < 3 || c.len() % 2 == 0 {
                return Err((cline, "formula 1 needs a0 followed by (B, C) pairs".into()));
            }
            let range_um = range.ok_or((kline, "formula 1 without wavelength_range".into()))?;
            Ok(Material::Sellmeier(Sellmeier {
                a0: c[0],
                terms: c[1..].chunks(2).map(|p| (p[0], p[1])).collect(),
                range_um,
            }))
        }
        other => Err((
            kline,
            format!("type `{other}` is not supported (allowed: tabulated nk, formula 1)"),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn malitson_file_equals_builtin() {
        let m = load_yml(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/pdk/materials/SiO2_nk_Malitson.yml"
        ))
        .unwrap();
        let a = m.n(0.532).unwrap();
        let b = Material::fused_silica().n(0.532).unwrap();
        assert!((a - b).abs() < 1e-12);
    }

    #[test]
    fn green_table_at_530nm() {
        let m = load_yml(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/pdk/materials/Si_nk_Green-2008.yml"
        ))
        .unwrap();
        let n = m.index(0.53).unwrap();
        assert!((n.re - 4.151).abs() < 1e-9 && (n.im - 0.033108).abs() < 1e-9);
    }

    #[test]
    fn unknown_type_is_rejected() {
        let e = parse_yml("DATA:\n  - type: formula 9\n").unwrap_err();
        assert_eq!(e.0, 2);
    }
}
