//! The metasurface face's GDS, streamed: rows of the lattice are independent, so batches of
//! rows are looked up and encoded into per-row byte buffers in parallel (rayon) and written in
//! row order, which keeps the bytes deterministic and the memory bounded by one batch. With the
//! octant hierarchy only the open octant, the axis and the diagonal are enumerated (1/8 of the
//! posts); runs of identical posts along a column of the octant (the tangential direction)
//! become AREFs. Flat: one SREF per post. Post cells come last, only those used, so the file
//! has a single top cell.

use super::lattice::{SiteChooser, OCTANT_ORIENTS, QUARTER_ORIENTS};
use super::marks::Poly;
use crate::error::Result;
use crate::gds::write::elements::{self as records, to_i32};
use crate::gds::{GdsStream, GdsTime, Orient};
use crate::mask::post_polygon::PostPolygon;
use crate::mask::Lattice;
use crate::progress::Progress;
use rayon::prelude::*;
use serde::Serialize;

/// Cell names of the hierarchy.
pub const OCTANT_CELL: &str = "OCTANT";
pub const AXIS_CELL: &str = "AXIS";
pub const DIAGONAL_CELL: &str = "DIAGONAL";

/// Name of post cell `k`.
pub fn post_cell_name(k: usize) -> String {
    format!("P{k}")
}

/// A polygon on a layer, for the top cell's non-post content.
#[derive(Debug, Clone)]
pub struct LayerPoly {
    pub layer: i16,
    pub datatype: i16,
    pub poly: Poly,
}

/// Everything the metasurface writer needs.
pub struct MetasurfaceJob<'a> {
    pub lib_name: String,
    pub top_name: String,
    pub dbu_nm: u32,
    pub time: GdsTime,
    pub lattice: Lattice,
    pub chooser: SiteChooser<'a>,
    pub posts: &'a [PostPolygon],
    pub post_layer: (i16, i16),
    pub symmetric: bool,
    pub arrays: bool,
    pub diagonal_arrays: bool,
    pub extras: Vec<LayerPoly>,
}

/// What was written.
#[derive(Debug, Clone, Serialize)]
pub struct MetasurfaceStats {
    /// `octant` (8-fold hierarchy) or `flat`.
    pub hierarchy: &'static str,
    pub posts: u64,
    pub posts_by_cell: Vec<u64>,
    pub srefs: u64,
    pub arefs: u64,
    /// Posts placed through AREFs (counted once per cell instance, before symmetry).
    pub posts_in_arefs: u64,
}

#[derive(Default, Clone)]
struct RowOut {
    buf: Vec<u8>,
    counts: Vec<u64>,
    srefs: u64,
    arefs: u64,
    in_arefs: u64,
}

impl RowOut {
    fn new(n: usize) -> Self {
        RowOut {
            counts: vec![0; n],
            ..Default::default()
        }
    }
}

/// Encode a run of `len` posts of cell `c` starting at `origin`, stepping `step`.
fn emit_run(
    out: &mut RowOut,
    names: &[String],
    c: u8,
    origin: (i64, i64),
    len: i64,
    step: (i64, i64),
    arrays: bool,
) -> Result<()> {
    let name = &names[c as usize];
    out.counts[c as usize] += len as u64;
    if arrays && len >= 2 {
        // One row: its (unused) step is the column step turned a quarter.
        let perp = (step.1.abs(), step.0.abs());
        records::aref(
            &mut out.buf,
            name,
            (to_i32(origin.0)?, to_i32(origin.1)?),
            len as i16,
            (to_i32(step.0)?, to_i32(step.1)?),
            1,
            (to_i32(perp.0)?, to_i32(perp.1)?),
        );
        out.arefs += 1;
        out.in_arefs += len as u64;
    } else {
        for k in 0..len {
            let (x, y) = (origin.0 + k * step.0, origin.1 + k * step.1);
            records::sref(&mut out.buf, name, to_i32(x)?, to_i32(y)?, Orient::IDENTITY);
        }
        out.srefs += len as u64;
    }
    Ok(())
}

/// Sites `(i, j)` for `j in j0..=j1` of column i (constant x), as runs of equal posts.
fn encode_column(
    job: &MetasurfaceJob,
    names: &[String],
    i: i64,
    j0: i64,
    j1: i64,
    arrays: bool,
    out: &mut RowOut,
) -> Result<()> {
    let p = job.lattice.pitch_dbu;
    let mut j = j0;
    while j <= j1 {
        let c = job.chooser.choose(i, j);
        let mut k = 1;
        while j + k <= j1 && k < i16::MAX as i64 && job.chooser.choose(i, j + k) == c {
            k += 1;
        }
        emit_run(out, names, c, (i * p, j * p), k, (0, p), arrays)?;
        j += k;
    }
    Ok(())
}

/// Sites `(s - j, j)` for `j in j0..=j1` (an anti-diagonal), as runs along (-p, p).
fn encode_antidiagonal(
    job: &MetasurfaceJob,
    names: &[String],
    s: i64,
    j0: i64,
    j1: i64,
    out: &mut RowOut,
) -> Result<()> {
    let p = job.lattice.pitch_dbu;
    let mut j = j0;
    while j <= j1 {
        let c = job.chooser.choose(s - j, j);
        let mut k = 1;
        while j + k <= j1 && k < i16::MAX as i64 && job.chooser.choose(s - j - k, j + k) == c {
            k += 1;
        }
        emit_run(out, names, c, ((s - j) * p, j * p), k, (-p, p), true)?;
        j += k;
    }
    Ok(())
}

/// Stream columns `cols` through `f` in parallel batches, writing them in order.
fn stream_columns(
    stream: &mut GdsStream,
    cols: Vec<i64>,
    n_posts: usize,
    progress: &Progress,
    totals: &mut RowOut,
    f: impl Fn(i64, &mut RowOut) -> Result<()> + Sync,
) -> Result<()> {
    const BATCH: usize = 64;
    for batch in cols.chunks(BATCH) {
        let outs: Vec<Result<RowOut>> = batch
            .par_iter()
            .map(|&i| {
                let mut o = RowOut::new(n_posts);
                o.buf.reserve(64 * 1024);
                f(i, &mut o)?;
                Ok(o)
            })
            .collect();
        for o in outs {
            let mut o = o?;
            stream.write(&mut o.buf)?;
            for (t, c) in totals.counts.iter_mut().zip(&o.counts) {
                *t += c;
            }
            totals.srefs += o.srefs;
            totals.arefs += o.arefs;
            totals.in_arefs += o.in_arefs;
        }
        progress.inc(batch.len() as u64);
    }
    Ok(())
}

impl MetasurfaceJob<'_> {
    /// Write the whole library to `stream`.
    pub fn write(&self, stream: &mut GdsStream, progress: &Progress) -> Result<MetasurfaceStats> {
        let n = self.posts.len();
        let names: Vec<String> = (0..n).map(post_cell_name).collect();
        let l = self.lattice;
        let p = l.pitch_dbu;
        to_i32(l.radius_dbu + p)?;
        let mut buf = Vec::with_capacity(1 << 16);
        records::library_head(&mut buf, &self.lib_name, self.dbu_nm, self.time)?;
        stream.write(&mut buf)?;
        let imax = l.imax();
        let mut used = vec![0u64; n];
        let mut stats = MetasurfaceStats {
            hierarchy: if self.symmetric { "octant" } else { "flat" },
            posts: 0,
            posts_by_cell: vec![0; n],
            srefs: 0,
            arefs: 0,
            posts_in_arefs: 0,
        };
        let mut add = |stats: &mut MetasurfaceStats, t: &RowOut, mult: u64| {
            for (k, &c) in t.counts.iter().enumerate() {
                stats.posts_by_cell[k] += mult * c;
                used[k] += c;
            }
            stats.srefs += t.srefs;
            stats.arefs += t.arefs;
            stats.posts_in_arefs += t.in_arefs;
        };
        if self.symmetric {
            let split = self.arrays && self.diagonal_arrays;
            progress.set_len(if split { 3 * imax } else { imax }.max(1) as u64);
            // Octant: columns i >= 2 (j in 1..i).
            records::struct_begin(&mut buf, OCTANT_CELL, self.time)?;
            stream.write(&mut buf)?;
            let mut oct = RowOut::new(n);
            stream_columns(
                stream,
                (2..=imax).collect(),
                n,
                progress,
                &mut oct,
                |i, o| {
                    let jend = if split {
                        l.octant_jend(i).min(i / 2)
                    } else {
                        l.octant_jend(i)
                    };
                    if jend >= 1 {
                        encode_column(self, &names, i, 1, jend, self.arrays, o)?;
                    }
                    Ok(())
                },
            )?;
            if split {
                // Upper half (2 j > i) by anti-diagonals s = i + j: j from s/3 + 1 to
                // (s - 1) / 2, inside the disc (r^2 falls as j grows along an anti-diagonal).
                stream_columns(
                    stream,
                    (3..=2 * imax).collect(),
                    n,
                    progress,
                    &mut oct,
                    |s, o| {
                        let (mut j0, j1) = (s / 3 + 1, (s - 1) / 2);
                        while j0 <= j1 && !l.contains(s - j0, j0) {
                            j0 += 1;
                        }
                        if j0 <= j1 {
                            encode_antidiagonal(self, &names, s, j0, j1, o)?;
                        }
                        Ok(())
                    },
                )?;
            }
            records::struct_end(&mut buf);
            // Axis (j = 0): a run along +x.
            records::struct_begin(&mut buf, AXIS_CELL, self.time)?;
            let mut axis = RowOut::new(n);
            axis.buf = std::mem::take(&mut buf);
            let mut i = 1;
            while i <= imax {
                let c = self.chooser.choose(i, 0);
                let mut k = 1;
                while i + k <= imax && k < i16::MAX as i64 && self.chooser.choose(i + k, 0) == c {
                    k += 1;
                }
                emit_run(&mut axis, &names, c, (i * p, 0), k, (p, 0), self.arrays)?;
                i += k;
            }
            records::struct_end(&mut axis.buf);
            // Diagonal (i = j): single references.
            records::struct_begin(&mut axis.buf, DIAGONAL_CELL, self.time)?;
            let mut diag = RowOut::new(n);
            for i in 1..=l.diag_max() {
                let c = self.chooser.choose(i, i);
                emit_run(&mut diag, &names, c, (i * p, i * p), 1, (p, p), false)?;
            }
            axis.buf.append(&mut diag.buf);
            records::struct_end(&mut axis.buf);
            stream.write(&mut axis.buf)?;
            // Top: eight octants, four axes, four diagonals, the centre post.
            records::struct_begin(&mut buf, &self.top_name, self.time)?;
            for o in OCTANT_ORIENTS {
                records::sref(&mut buf, OCTANT_CELL, 0, 0, o);
            }
            for o in QUARTER_ORIENTS {
                records::sref(&mut buf, AXIS_CELL, 0, 0, o);
            }
            if l.diag_max() >= 1 {
                for o in QUARTER_ORIENTS {
                    records::sref(&mut buf, DIAGONAL_CELL, 0, 0, o);
                }
            }
            let mut centre = RowOut::new(n);
            let c0 = self.chooser.choose(0, 0);
            emit_run(&mut centre, &names, c0, (0, 0), 1, (p, 0), false)?;
            buf.append(&mut centre.buf);
            add(&mut stats, &oct, 8);
            add(&mut stats, &axis, 4);
            add(&mut stats, &diag, 4);
            add(&mut stats, &centre, 1);
            stats.srefs += 8 + 4 + if l.diag_max() >= 1 { 4 } else { 0 };
        } else {
            progress.set_len((2 * imax + 1) as u64);
            records::struct_begin(&mut buf, &self.top_name, self.time)?;
            stream.write(&mut buf)?;
            let mut all = RowOut::new(n);
            stream_columns(
                stream,
                (-imax..=imax).collect(),
                n,
                progress,
                &mut all,
                |i, o| {
                    let j = l.jmax(i).unwrap_or(-1);
                    if j >= 0 {
                        encode_column(self, &names, i, -j, j, false, o)?;
                    }
                    Ok(())
                },
            )?;
            add(&mut stats, &all, 1);
        }
        for e in &self.extras {
            records::boundary(&mut buf, e.layer, e.datatype, &records::pts_i32(&e.poly)?)?;
        }
        records::struct_end(&mut buf);
        // Post cells actually used.
        for (k, post) in self.posts.iter().enumerate() {
            if used[k] == 0 {
                continue;
            }
            records::struct_begin(&mut buf, &names[k], self.time)?;
            records::boundary(
                &mut buf,
                self.post_layer.0,
                self.post_layer.1,
                &records::pts_i32(&post.vertices)?,
            )?;
            records::struct_end(&mut buf);
        }
        records::library_end(&mut buf);
        stream.write(&mut buf)?;
        stats.posts = stats.posts_by_cell.iter().sum();
        Ok(stats)
    }
}
