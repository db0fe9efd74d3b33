//! Alignment marks, keep-outs, die outline and labels, in metasurface-face coordinates (dbu).
//! Box-in-box design from the PDK (`[marks]`): the metasurface face carries a cross, the
//! aperture face a square frame around it; the first mark (+x, +y on the metasurface face)
//! carries a triangular flag. The aperture face is the mirror image (x -> -x) of this plan.

use super::font;
use crate::pdk::MarkRules;
use serde::Serialize;

/// A polygon in dbu (counter-clockwise, not closed).
pub type Poly = Vec<(i64, i64)>;

/// Axis-aligned rectangle as a polygon.
pub fn rect(x0: i64, y0: i64, x1: i64, y1: i64) -> Poly {
    vec![(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
}

/// Mirror a polygon x -> -x (order reversed to stay counter-clockwise).
pub fn mirror_x(p: &Poly) -> Poly {
    p.iter().rev().map(|&(x, y)| (-x, y)).collect()
}

/// The mark plan in dbu.
#[derive(Debug, Clone, Serialize)]
pub struct MarkPlan {
    /// Mark centres on the metasurface face; index 0 carries the flag.
    pub centres_dbu: Vec<(i64, i64)>,
    /// Half side of the frame (the mark's core box).
    pub half_frame_dbu: i64,
    pub frame_width_dbu: i64,
    pub half_cross_dbu: i64,
    pub cross_width_dbu: i64,
    pub flag_dbu: i64,
    /// Half side of each keep-out square (= clear window in the aperture film).
    pub half_keepout_dbu: i64,
    /// Vernier bars per vernier (0: none), the metasurface face's pitch, the aperture face's
    /// extra pitch (the resolution), bar width and length, gap from the keep-out.
    pub vernier_bars: usize,
    pub vernier_pitch_dbu: i64,
    pub vernier_step_dbu: i64,
    pub vernier_bar_dbu: [i64; 2],
    pub vernier_gap_dbu: i64,
}

/// Which face a vernier is drawn for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Face {
    Metasurface,
    Aperture,
}

impl MarkPlan {
    /// Four marks at (+-ox, +-oy) (dbu), counter-clockwise from (+ox, +oy).
    pub fn new(m: &MarkRules, offset_dbu: (i64, i64), um: impl Fn(f64) -> i64) -> Self {
        let (ox, oy) = offset_dbu;
        let half_frame = um(m.frame_um) / 2;
        MarkPlan {
            centres_dbu: vec![(ox, oy), (-ox, oy), (-ox, -oy), (ox, -oy)],
            half_frame_dbu: half_frame,
            frame_width_dbu: um(m.frame_width_um),
            half_cross_dbu: um(m.cross_um) / 2,
            cross_width_dbu: um(m.cross_width_um),
            flag_dbu: um(m.flag_um),
            half_keepout_dbu: half_frame + um(m.keepout_um),
            vernier_bars: m.vernier_bars,
            vernier_pitch_dbu: um(m.vernier_pitch_um),
            vernier_step_dbu: um(m.vernier_step_um),
            vernier_bar_dbu: [um(m.vernier_bar_um[0]), um(m.vernier_bar_um[1])],
            vernier_gap_dbu: um(m.vernier_gap_um),
        }
    }

    /// The verniers of every mark for `face` (metasurface-face coordinates; the caller mirrors
    /// the aperture face): beyond each mark's keep-out on the side away from the die centre, an
    /// x vernier (bars along x, read for the x offset) past it in y and a y vernier past it in x.
    /// Bar k sits at k pitch from the vernier's centre, the pitch being `vernier_pitch_dbu` on
    /// the metasurface face and that plus `vernier_step_dbu` on the aperture face; the centre
    /// bar is 1.5 times as long (symmetric), so the faces' bar sets share their centre.
    pub fn verniers(&self, face: Face) -> Vec<Poly> {
        if self.vernier_bars == 0 {
            return Vec::new();
        }
        let p = self.vernier_pitch_dbu
            + match face {
                Face::Metasurface => 0,
                Face::Aperture => self.vernier_step_dbu,
            };
        let [w, l] = self.vernier_bar_dbu;
        let n = (self.vernier_bars / 2) as i64;
        let off = self.half_keepout_dbu + self.vernier_gap_dbu + 3 * l / 4;
        let mut out = Vec::new();
        let away = |c: i64| if c < 0 { -1 } else { 1 };
        for &(cx, cy) in &self.centres_dbu {
            let (sx, sy) = (away(cx), away(cy));
            for k in -n..=n {
                let h = if k == 0 { 3 * l / 4 } else { l / 2 };
                // x vernier: vertical bars at x = cx + k p, centred at y = cy + sy off.
                let (x, y) = (cx + k * p, cy + sy * off);
                out.push(rect(x - w / 2, y - h, x + w / 2, y + h));
                // y vernier: horizontal bars at y = cy + k p, centred at x = cx + sx off.
                let (x, y) = (cx + sx * off, cy + k * p);
                out.push(rect(x - h, y - w / 2, x + h, y + w / 2));
            }
        }
        out
    }

    /// The cross of each mark (metasurface face), one 12-vertex polygon each.
    pub fn crosses(&self) -> Vec<Poly> {
        let (h, w) = (self.half_cross_dbu, self.cross_width_dbu / 2);
        self.centres_dbu
            .iter()
            .map(|&(cx, cy)| {
                [
                    (w, -h),
                    (w, -w),
                    (h, -w),
                    (h, w),
                    (w, w),
                    (w, h),
                    (-w, h),
                    (-w, w),
                    (-h, w),
                    (-h, -w),
                    (-w, -w),
                    (-w, -h),
                ]
                .iter()
                .map(|&(x, y)| (cx + x, cy + y))
                .collect()
            })
            .collect()
    }

    /// The frame of each mark (aperture face, before mirroring): four abutting bars.
    pub fn frames(&self) -> Vec<Poly> {
        let (h, t) = (self.half_frame_dbu, self.frame_width_dbu);
        let mut out = Vec::new();
        for &(cx, cy) in &self.centres_dbu {
            out.push(rect(cx - h, cy - h, cx + h, cy - h + t));
            out.push(rect(cx - h, cy + h - t, cx + h, cy + h));
            out.push(rect(cx - h, cy - h + t, cx - h + t, cy + h - t));
            out.push(rect(cx + h - t, cy - h + t, cx + h, cy + h - t));
        }
        out
    }

    /// The orientation flag beside mark 0: a right triangle outside the frame's (+x, +y) corner,
    /// legs along +x and +y... pointing away from the die centre.
    pub fn flag(&self) -> Poly {
        let (cx, cy) = self.centres_dbu[0];
        let g = self.half_frame_dbu + self.frame_width_dbu;
        let (sx, sy) = (cx.signum().max(1), cy.signum().max(1));
        let (x0, y0) = (cx + sx * g, cy + sy * g);
        let f = self.flag_dbu;
        let tri = vec![(x0, y0), (x0 + sx * f, y0), (x0, y0 + sy * f)];
        if sx * sy > 0 {
            tri
        } else {
            tri.into_iter().rev().collect()
        }
    }

    /// Keep-out squares around the marks.
    pub fn keepouts(&self) -> Vec<Poly> {
        let k = self.half_keepout_dbu;
        self.centres_dbu
            .iter()
            .map(|&(cx, cy)| rect(cx - k, cy - k, cx + k, cy + k))
            .collect()
    }
}

/// Label rectangles for `text`, centred at (cx, y0) horizontally, with a dot size that fits
/// `max_width` (at most `dot`).
pub fn label(text: &str, cx: i64, y0: i64, dot: i64, max_width: i64) -> Vec<Poly> {
    let n = text.chars().count().max(1) as i64;
    let dot = dot.min(max_width / (6 * n)).max(1);
    let w = font::text_width(text, dot);
    font::text_rects(text, (cx - w / 2, y0), dot)
        .into_iter()
        .map(|r| r.to_vec())
        .collect()
}
