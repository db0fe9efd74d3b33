//! The hierarchy of a parsed file: its single top cell, a check that references form no cycle
//! and stay within a depth limit, the flat polygon count of every cell (saturating, checked
//! against a limit before any walk), and a parallel walk that visits every placed polygon with
//! its accumulated transform through a callback, in per-thread states merged at the end. The
//! flat layout is never materialised.

use super::framing::GdsError;
use super::transform::Transform;
use super::GdsLibrary;
use rayon::prelude::*;

/// Bounds of the walk.
#[derive(Debug, Clone)]
pub struct WalkLimits {
    /// Deepest reference nesting.
    pub max_depth: usize,
    /// Most polygons the flattened top cell may hold.
    pub max_flat_polygons: u64,
    /// Cells whose flat count exceeds this are walked in parallel over their references.
    pub parallel_threshold: u64,
}

impl Default for WalkLimits {
    fn default() -> Self {
        WalkLimits {
            max_depth: 64,
            max_flat_polygons: 4_000_000_000,
            parallel_threshold: 1 << 14,
        }
    }
}

/// One placed polygon: `lib.cells[cell].polygons[poly]` under `xf`.
#[derive(Debug, Clone, Copy)]
pub struct Placement {
    pub cell: usize,
    pub poly: usize,
    pub xf: Transform,
}

/// A checked hierarchy, ready to walk.
pub struct Hierarchy<'a> {
    pub lib: &'a GdsLibrary,
    pub top: usize,
    /// Flat polygon count of each cell.
    pub flat: Vec<u64>,
    /// Cells in post-order (every cell after the cells it references).
    pub order: Vec<usize>,
}

impl<'a> Hierarchy<'a> {
    /// Find the top cell (`top` by name, else the one cell nobody references), reject cycles,
    /// excessive depth and flat counts beyond the limit.
    pub fn new(
        lib: &'a GdsLibrary,
        top: Option<&str>,
        limits: &WalkLimits,
    ) -> Result<Self, GdsError> {
        let n = lib.cells.len();
        if n == 0 {
            return Err(GdsError::at(0, "the library has no cells"));
        }
        // Cycle and depth check: iterative DFS with colours; order = post-order.
        let mut colour = vec![0u8; n];
        let mut depth_of = vec![0usize; n];
        let mut order = Vec::with_capacity(n);
        for start in 0..n {
            if colour[start] != 0 {
                continue;
            }
            let mut stack: Vec<(usize, usize)> = vec![(start, 0)];
            colour[start] = 1;
            while let Some(&mut (c, ref mut k)) = stack.last_mut() {
                let refs = &lib.cells[c].refs;
                if *k < refs.len() {
                    let r = &refs[*k];
                    *k += 1;
                    match colour[r.cell] {
                        0 => {
                            colour[r.cell] = 1;
                            if stack.len() > limits.max_depth {
                                return Err(GdsError::at(
                                    r.offset,
                                    format!(
                                        "reference nesting deeper than {} below cell {:?}",
                                        limits.max_depth, lib.cells[start].name
                                    ),
                                ));
                            }
                            stack.push((r.cell, 0));
                        }
                        1 => {
                            let path: Vec<&str> = stack
                                .iter()
                                .skip_while(|(s, _)| *s != r.cell)
                                .map(|(s, _)| lib.cells[*s].name.as_str())
                                .collect();
                            return Err(GdsError::at(
                                r.offset,
                                format!(
                                    "reference cycle: {} -> {}",
                                    path.join(" -> "),
                                    lib.cells[r.cell].name
                                ),
                            ));
                        }
                        _ => {}
                    }
                } else {
                    colour[c] = 2;
                    depth_of[c] = refs.iter().map(|r| depth_of[r.cell] + 1).max().unwrap_or(0);
                    if depth_of[c] > limits.max_depth {
                        return Err(GdsError::at(
                            lib.cells[c].offset,
                            format!(
                                "cell {:?}: reference nesting deeper than {}",
                                lib.cells[c].name, limits.max_depth
                            ),
                        ));
                    }
                    order.push(c);
                    stack.pop();
                }
            }
        }
        let mut flat = vec![0u64; n];
        for &c in &order {
            let cell = &lib.cells[c];
            let mut f = cell.polygons.len() as u64;
            for r in &cell.refs {
                f = f.saturating_add(r.instances().saturating_mul(flat[r.cell]));
            }
            flat[c] = f;
        }
        let mut referenced = vec![false; n];
        for c in &lib.cells {
            for r in &c.refs {
                referenced[r.cell] = true;
            }
        }
        let top = match top {
            Some(name) => lib
                .cell(name)
                .ok_or_else(|| GdsError::at(0, format!("top cell {name:?} not found")))?,
            None => {
                let tops: Vec<usize> = (0..n).filter(|&c| !referenced[c]).collect();
                if tops.len() != 1 {
                    let names: Vec<&str> =
                        tops.iter().map(|&c| lib.cells[c].name.as_str()).collect();
                    return Err(GdsError::at(
                        0,
                        format!(
                            "expected exactly one top cell, found {}: {}",
                            tops.len(),
                            names.join(", ")
                        ),
                    ));
                }
                tops[0]
            }
        };
        if flat[top] > limits.max_flat_polygons {
            let cell = &lib.cells[top];
            let worst = cell
                .refs
                .iter()
                .max_by_key(|r| r.instances().saturating_mul(flat[r.cell]))
                .map(|r| {
                    format!(
                        ", largest contribution from the reference at byte {}",
                        r.offset
                    )
                })
                .unwrap_or_default();
            return Err(GdsError::at(
                cell.offset,
                format!(
                    "top cell {:?} expands to {} polygons, more than the limit {}{worst}",
                    cell.name, flat[top], limits.max_flat_polygons
                ),
            ));
        }
        Ok(Hierarchy {
            lib,
            top,
            flat,
            order,
        })
    }

    /// Number of polygons placed by the top cell.
    pub fn flat_polygons(&self) -> u64 {
        self.flat[self.top]
    }

    /// How many times the top cell places the polygons `local(cell)` counts in each cell
    /// (saturating): the exact flat count of a class of polygons, computed over the cells, not
    /// the placements, so a caller can refuse a hierarchy before walking it.
    pub fn flat_count(&self, local: impl Fn(usize) -> u64) -> u64 {
        let mut f = vec![0u64; self.flat.len()];
        for &c in &self.order {
            let mut n = local(c);
            for r in &self.lib.cells[c].refs {
                n = n.saturating_add(r.instances().saturating_mul(f[r.cell]));
            }
            f[c] = n;
        }
        f[self.top]
    }

    /// Visit every placed polygon of the top cell. `make` creates a per-thread state,
    /// `visit` is called for each placement, `merge` combines states.
    pub fn walk<S, M, V, G>(&self, limits: &WalkLimits, make: M, visit: V, merge: G) -> S
    where
        S: Send,
        M: Fn() -> S + Sync,
        V: Fn(&mut S, &Placement) + Sync,
        G: Fn(S, S) -> S + Sync,
    {
        let ctx = Ctx {
            h: self,
            make: &make,
            visit: &visit,
            merge: &merge,
            threshold: limits.parallel_threshold,
        };
        let mut s = make();
        s = ctx.cell(self.top, &Transform::IDENTITY, s);
        s
    }
}

struct Ctx<'h, 'a, M, V, G> {
    h: &'h Hierarchy<'a>,
    make: &'h M,
    visit: &'h V,
    merge: &'h G,
    threshold: u64,
}

impl<S, M, V, G> Ctx<'_, '_, M, V, G>
where
    S: Send,
    M: Fn() -> S + Sync,
    V: Fn(&mut S, &Placement) + Sync,
    G: Fn(S, S) -> S + Sync,
{
    fn cell(&self, c: usize, xf: &Transform, mut s: S) -> S {
        let cell = &self.h.lib.cells[c];
        for (pi, _) in cell.polygons.iter().enumerate() {
            (self.visit)(
                &mut s,
                &Placement {
                    cell: c,
                    poly: pi,
                    xf: *xf,
                },
            );
        }
        if self.h.flat[c] > self.threshold && cell.refs.len() > 1 {
            let chunk = (cell.refs.len() / 64).max(1);
            let sub = cell
                .refs
                .par_chunks(chunk)
                .fold(self.make, |mut s, refs| {
                    for r in refs {
                        s = self.reference(r, xf, s);
                    }
                    s
                })
                .reduce(self.make, self.merge);
            s = (self.merge)(s, sub);
        } else {
            for r in &cell.refs {
                s = self.reference(r, xf, s);
            }
        }
        s
    }

    fn reference(&self, r: &super::Reference, xf: &Transform, mut s: S) -> S {
        // A cell that places no polygon is not walked: time stays bounded by the polygons
        // placed, whatever the number of empty instances.
        if self.h.flat[r.cell] == 0 {
            return s;
        }
        let base = Transform::from_strans(&r.strans, (0.0, 0.0));
        let (ox, oy) = (r.origin.0 as i64, r.origin.1 as i64);
        match r.array {
            None => {
                let t = xf.then_inner(&base.translated(ox, oy));
                self.cell(r.cell, &t, s)
            }
            Some(a) => {
                let (cols, rows) = (a.cols as i64, a.rows as i64);
                let (cx, cy) = (a.col_end.0 as i64 - ox, a.col_end.1 as i64 - oy);
                let (rx, ry) = (a.row_end.0 as i64 - ox, a.row_end.1 as i64 - oy);
                let exact = cx % cols == 0 && cy % cols == 0 && rx % rows == 0 && ry % rows == 0;
                let par =
                    self.h.flat[r.cell].saturating_mul(r.instances()) > self.threshold && rows > 1;
                let row = |j: i64, mut s: S| -> S {
                    for i in 0..cols {
                        let inst = if exact {
                            base.translated(
                                ox + i * (cx / cols) + j * (rx / rows),
                                oy + i * (cy / cols) + j * (ry / rows),
                            )
                        } else {
                            let (m, _) = base.as_f64();
                            Transform::General {
                                m,
                                t: [
                                    ox as f64
                                        + (i * cx) as f64 / cols as f64
                                        + (j * rx) as f64 / rows as f64,
                                    oy as f64
                                        + (i * cy) as f64 / cols as f64
                                        + (j * ry) as f64 / rows as f64,
                                ],
                            }
                        };
                        s = self.cell(r.cell, &xf.then_inner(&inst), s);
                    }
                    s
                };
                if par {
                    let sub = (0..rows)
                        .into_par_iter()
                        .fold(self.make, |s, j| row(j, s))
                        .reduce(self.make, self.merge);
                    s = (self.merge)(s, sub);
                } else {
                    for j in 0..rows {
                        s = row(j, s);
                    }
                }
                s
            }
        }
    }
}
