//! Join the partials of a sharded back-simulation ([`super::shard`]) into the folder the
//! unsharded run writes: the same `mtf.json` bytes, the same per-case files (copied, each
//! checked against its sha256) and the efficiency chart drawn from the same numbers. Merge
//! computes nothing: it checks that the partials are one run's (one N, each shard once, the same
//! identity and header, each holding exactly its cases, nothing edited), then orders the
//! records and writes. Every check runs before the first write.

use super::shard::{Partial, PartialBody, FORMAT, PARTIAL_JSON};
use super::BacksimReport;
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// One partial read and checked against its own checksum.
pub struct Read {
    /// The `partial.json` file.
    pub path: PathBuf,
    /// Its shard folder (where its files lie).
    pub dir: PathBuf,
    pub body: PartialBody,
}

/// Read `arg` (a shard folder or its `partial.json`): parsed, of this format, its checksum
/// matching its contents.
pub fn read_partial(arg: &Path) -> Result<Read> {
    let path = if arg.is_dir() {
        arg.join(PARTIAL_JSON)
    } else {
        arg.to_path_buf()
    };
    let dir = path
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."));
    let text = crate::io::read_text(&path)?;
    let partial: Partial = serde_json::from_str(&text).map_err(|e| {
        Error::input(
            &path,
            "partial",
            format!("not a readable shard partial (truncated or edited?): {e}"),
        )
    })?;
    if partial.body.format != FORMAT {
        return Err(Error::input(
            &path,
            "body.format",
            format!(
                "{:?} (allowed: {FORMAT:?}, written by this metafab's backsim --shard)",
                partial.body.format
            ),
        ));
    }
    let s = partial.body.shard;
    if s.count == 0 || s.index == 0 || s.index > s.count {
        return Err(Error::input(
            &path,
            "body.shard",
            format!("{}/{} (allowed: I/N with 1 <= I <= N)", s.index, s.count),
        ));
    }
    let folder = &partial.body.identity.folder;
    if !folder.starts_with("backsim") || !safe_relative(folder) || folder.contains('/') {
        return Err(Error::input(
            &path,
            "body.identity.folder",
            format!("{folder:?} (allowed: a backsim folder name such as \"backsim\")"),
        ));
    }
    if super::shard::body_sha256(&partial.body)? != partial.sha256 {
        return Err(Error::input(
            &path,
            "sha256",
            "the contents do not match their checksum (edited or truncated?); run that shard again",
        ));
    }
    Ok(Read {
        path,
        dir,
        body: partial.body,
    })
}

/// The first key of two JSON objects whose values differ.
fn first_difference<T: serde::Serialize>(a: &T, b: &T) -> Option<String> {
    let (a, b) = (serde_json::to_value(a).ok()?, serde_json::to_value(b).ok()?);
    match (a.as_object(), b.as_object()) {
        (Some(x), Some(y)) => x
            .iter()
            .find(|(k, v)| y.get(*k) != Some(v))
            .map(|(k, _)| k.clone())
            .or_else(|| y.keys().find(|k| !x.contains_key(*k)).cloned()),
        _ => (a != b).then(String::new),
    }
}

/// Check that `parts` are every shard of one run, each once, each holding exactly its cases and
/// its files unchanged; return them in shard order.
pub fn check(mut parts: Vec<Read>) -> Result<Vec<Read>> {
    let Some(first) = parts.first() else {
        return Err(Error::input("merge", "partials", "none given"));
    };
    let n = first.body.shard.count;
    if let Some(p) = parts.iter().find(|p| p.body.shard.count != n) {
        return Err(Error::input(
            &p.path,
            "shard",
            format!(
                "shards of different N: this is shard {} but {} is shard {} (allowed: the N shards of one run)",
                p.body.shard,
                first.path.display(),
                first.body.shard
            ),
        ));
    }
    parts.sort_by_key(|p| p.body.shard.index);
    for w in parts.windows(2) {
        if w[0].body.shard.index == w[1].body.shard.index {
            return Err(Error::input(
                &w[1].path,
                "shard",
                format!(
                    "duplicate shard: {} is shard {} too (allowed: each of the {n} shards once)",
                    w[0].path.display(),
                    w[1].body.shard
                ),
            ));
        }
    }
    let missing: Vec<String> = (1..=n)
        .filter(|i| !parts.iter().any(|p| p.body.shard.index == *i))
        .map(|i| i.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(Error::input(
            &parts[0].path,
            "shard",
            format!(
                "missing shard {} of {n} (given: {}; allowed: all {n} shards of the run)",
                missing.join(", "),
                parts
                    .iter()
                    .map(|p| p.body.shard.index.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    }
    let (id0, h0, path0) = (
        &parts[0].body.identity,
        &parts[0].body.header,
        &parts[0].path,
    );
    for p in &parts[1..] {
        if let Some(k) = first_difference(id0, &p.body.identity) {
            return Err(Error::input(
                &p.path,
                format!("identity.{k}"),
                format!(
                    "differs from {}'s: shards of different inputs (allowed: shards of one recipe, design, masks, PDK, options and metafab build)",
                    path0.display()
                ),
            ));
        }
        if let Some(k) = first_difference(h0, &p.body.header) {
            return Err(Error::input(
                &p.path,
                format!("header.{k}"),
                format!(
                    "differs from {}'s: shards of different runs",
                    path0.display()
                ),
            ));
        }
    }
    let cases = super::case_list(&id0.options);
    let axis = super::axis_case(&cases);
    for p in &parts {
        let b = &p.body;
        let want = b.shard.cases(cases.len());
        let have: Vec<usize> = b.cases.iter().map(|r| r.index).collect();
        if b.total_cases != cases.len() || have != want {
            return Err(Error::input(
                &p.path,
                "cases",
                format!(
                    "holds cases {have:?} of {}, but shard {} of a run of {} cases holds {want:?}",
                    b.total_cases,
                    b.shard,
                    cases.len()
                ),
            ));
        }
        for r in &b.cases {
            let (wl, a) = cases[r.index];
            let same =
                r.wavelength_um.to_bits() == wl.to_bits() && r.angle_deg.to_bits() == a.to_bits();
            if !same || r.usaf.is_some() != (axis == Some(r.index)) {
                return Err(Error::input(
                    &p.path,
                    format!("cases[{}]", r.index),
                    format!(
                        "is not case {} of the run's options ({a} deg, {wl} um)",
                        r.index
                    ),
                ));
            }
            for f in &r.field.files {
                if !b.files.iter().any(|d| &d.path == f) {
                    return Err(Error::input(
                        &p.path,
                        "files",
                        format!("lists no sha256 for {f}"),
                    ));
                }
            }
        }
        for d in &b.files {
            let file = p.dir.join(&d.path);
            if !safe_relative(&d.path) {
                return Err(Error::input(
                    &p.path,
                    "files",
                    format!("{:?} is not a path inside the shard folder", d.path),
                ));
            }
            match crate::io::sha256_file(&file) {
                Some(s) if s == d.sha256 => {}
                Some(_) => {
                    return Err(Error::input(
                        &file,
                        "sha256",
                        format!(
                            "differs from {}'s (edited or truncated?); run that shard again",
                            p.path.display()
                        ),
                    ))
                }
                None => {
                    return Err(Error::input(
                        &file,
                        "file",
                        format!(
                            "not found (listed by {}); run that shard again",
                            p.path.display()
                        ),
                    ))
                }
            }
        }
    }
    Ok(parts)
}

/// A relative path of plain components (no `..`, no root).
fn safe_relative(p: &str) -> bool {
    let p = Path::new(p);
    !p.as_os_str().is_empty()
        && p.components()
            .all(|c| matches!(c, std::path::Component::Normal(_)))
}

/// The run folder of a partial at `DIR/<folder>_shards/shard-I-of-N/partial.json`: `DIR`.
pub fn run_dir_of(read: &Read) -> Option<PathBuf> {
    let shards = read.dir.parent()?;
    let name = shards.file_name()?.to_str()?;
    let want = format!("{}_shards", read.body.identity.folder);
    let own = read.dir.file_name()?.to_str()? == read.body.shard.dir_name();
    if name != want || !own {
        return None;
    }
    let dir = shards.parent()?;
    Some(if dir.as_os_str().is_empty() {
        PathBuf::from(".")
    } else {
        dir.to_path_buf()
    })
}

/// The output folder of checked partials (from [`check`]) in run folder `run_dir`:
/// `run_dir/<folder>`.
pub fn out_dir(parts: &[Read], run_dir: &Path) -> PathBuf {
    run_dir.join(&parts[0].body.identity.folder)
}

/// Write the merged run of checked partials (from [`check`]) into `out`: every case's files
/// (each read, checked against its sha256 and written atomically), the efficiency chart, and
/// `mtf.json` last; return the report.
pub fn write(parts: Vec<Read>, out: &Path) -> Result<BacksimReport> {
    let wavelengths = parts[0].body.identity.options.wavelengths_um.clone();
    let header = parts[0].body.header.clone();
    let mut copies: Vec<(PathBuf, String, String)> = Vec::new();
    let mut records = Vec::new();
    for p in parts {
        for d in &p.body.files {
            if let Some((_, _, sha)) = copies.iter().find(|c| c.1 == d.path) {
                if *sha != d.sha256 {
                    return Err(Error::input(
                        &p.path,
                        "files",
                        format!("{} differs from another shard's file of that name", d.path),
                    ));
                }
                continue;
            }
            copies.push((p.dir.join(&d.path), d.path.clone(), d.sha256.clone()));
        }
        records.extend(p.body.cases);
    }
    records.sort_by_key(|r| r.index);
    let points = super::efficiency_points(&records);
    let report = super::assemble(header, records)?;
    for (from, rel, sha) in &copies {
        let bytes = std::fs::read(from).map_err(|e| Error::io(from, e))?;
        if crate::io::sha256_hex(&bytes) != *sha {
            return Err(Error::input(
                from,
                "sha256",
                "changed while merging; run that shard again",
            ));
        }
        crate::io::write_atomic(out.join(rel), &bytes)?;
    }
    super::write_report(out, &wavelengths, &points, &report)?;
    Ok(report)
}
