//! The report's last table: the sha256 of every input (recipe, PDK library and rules, MTF
//! baseline) and of every output file in the folder, each compared with the sha256 `run.json`
//! recorded when the stage wrote it. The report itself is left out (it cannot hold its own
//! hash), and so are temporary files.

use super::inputs::{arr, s};
use super::page::{cell, esc, ncell, table};
use super::Outputs;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Every file under `d`, recursively, sorted by path.
fn files_under(d: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(d) else {
        return;
    };
    let mut v: Vec<PathBuf> = rd.flatten().map(|e| e.path()).collect();
    v.sort();
    for p in v {
        if p.is_dir() {
            files_under(&p, out);
        } else if p.is_file() {
            out.push(p);
        }
    }
}

/// The table's HTML.
pub fn listing(o: &Outputs, recipe: Option<&Path>, all: bool) -> String {
    let mut recorded: BTreeMap<String, String> = BTreeMap::new();
    if let Some(r) = o.run.value() {
        for st in arr(r, "stages") {
            if let Some(m) = st.get("outputs").and_then(|m| m.as_object()) {
                for (k, v) in m {
                    if let Some(h) = v.as_str() {
                        recorded.insert(k.clone(), h.to_string());
                    }
                }
            }
        }
    }
    let mut rows = Vec::new();
    let mut input = |what: &str, p: &Path, expect: Option<&str>| {
        let (bytes, hash) = match (std::fs::metadata(p), crate::io::sha256_file(p)) {
            (Ok(m), Some(h)) => (m.len().to_string(), h),
            _ => ("-".to_string(), "not found".to_string()),
        };
        let check = match expect {
            Some(e) if e == hash => ("pass".to_string(), "matches the stages' record".to_string()),
            Some(_) if hash == "not found" => ("notrun".to_string(), "not found".to_string()),
            Some(_) => (
                "fail".to_string(),
                "differs from the stages' record".to_string(),
            ),
            None => (String::new(), "-".to_string()),
        };
        rows.push(vec![
            cell(what),
            (
                String::new(),
                format!("<code>{}</code>", esc(&p.display().to_string())),
            ),
            ncell(bytes),
            (String::new(), format!("<code>{hash}</code>")),
            (check.0, esc(&check.1)),
        ]);
    };
    if let Some(r) = recipe {
        input("input: recipe", r, None);
    }
    if let Some(p) = o.pdk_record() {
        if let Some(lib) = s(p, &["library_file"]) {
            if !lib.starts_with('<') {
                input(
                    "input: PDK library",
                    Path::new(lib),
                    s(p, &["library_sha256"]),
                );
            }
        }
        if let Some(folder) = s(p, &["folder"]) {
            if !folder.starts_with('<') {
                input(
                    "input: PDK rules",
                    &Path::new(folder).join("rules.toml"),
                    s(p, &["rules_sha256"]),
                );
            }
        }
    }
    if let Some(b) = o.compare.value().and_then(|c| s(c, &["baseline"])) {
        input("input: MTF baseline", Path::new(b), None);
    }
    let mut files = Vec::new();
    if all {
        files_under(&o.dir, &mut files);
    } else {
        files = recorded.keys().map(|k| o.dir.join(k)).collect();
    }
    for p in files {
        let rel = super::sections::rel(&o.dir, &p);
        if rel == super::REPORT_HTML || rel.ends_with(".tmp") {
            continue;
        }
        let bytes = std::fs::metadata(&p).map_or("-".to_string(), |m| m.len().to_string());
        let hash = crate::io::sha256_file(&p).unwrap_or_else(|| "unreadable".to_string());
        let check = match recorded.get(&rel) {
            Some(e) if *e == hash => ("pass", "matches run.json"),
            Some(_) => ("fail", "differs from run.json"),
            None => ("", "not recorded by run.json"),
        };
        rows.push(vec![
            cell("output"),
            (String::new(), format!("<code>{}</code>", esc(&rel))),
            ncell(bytes),
            (String::new(), format!("<code>{hash}</code>")),
            (check.0.to_string(), esc(check.1)),
        ]);
    }
    table(
        &["file", "path", "bytes", "sha256", "against the record"],
        &rows,
    )
}
