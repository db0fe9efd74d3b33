//! A tiny GDSII encoder for crafting test masks (good and deliberately broken): raw records,
//! polygons, SREF/AREF with STRANS/MAG/ANGLE. Independent of the layout stage's writer.

#![allow(dead_code)]

/// Encode a GDS 8-byte real.
pub fn real8(v: f64) -> [u8; 8] {
    if v == 0.0 {
        return [0; 8];
    }
    let neg = v < 0.0;
    let mut m = v.abs();
    let mut e: i32 = 64;
    while m >= 1.0 {
        m /= 16.0;
        e += 1;
    }
    while m < 1.0 / 16.0 {
        m *= 16.0;
        e -= 1;
    }
    let mant = (m * 2f64.powi(56)).round() as u64;
    let mut b = [0u8; 8];
    b[0] = (e as u8) | if neg { 0x80 } else { 0 };
    for i in 0..7 {
        b[1 + i] = (mant >> (8 * (6 - i))) as u8;
    }
    b
}

/// Reference transform for the encoder.
#[derive(Debug, Clone, Copy, Default)]
pub struct Xf {
    pub reflect: bool,
    pub mag: Option<f64>,
    pub angle: Option<f64>,
}

/// A GDS byte stream under construction.
pub struct Gds {
    pub bytes: Vec<u8>,
}

impl Gds {
    /// HEADER, BGNLIB, LIBNAME, UNITS (1 nm database unit).
    pub fn new() -> Self {
        let mut g = Gds { bytes: Vec::new() };
        g.rec(0x00, 2, &600i16.to_be_bytes());
        g.rec(0x01, 2, &[0u8; 24]);
        g.str_rec(0x02, "LIB");
        let mut u = Vec::new();
        u.extend_from_slice(&real8(1e-3));
        u.extend_from_slice(&real8(1e-9));
        g.rec(0x03, 5, &u);
        g
    }

    /// A raw record (length computed).
    pub fn rec(&mut self, rtype: u8, dtype: u8, data: &[u8]) -> &mut Self {
        let len = (data.len() + 4) as u16;
        self.bytes.extend_from_slice(&len.to_be_bytes());
        self.bytes.push(rtype);
        self.bytes.push(dtype);
        self.bytes.extend_from_slice(data);
        self
    }

    pub fn str_rec(&mut self, rtype: u8, s: &str) -> &mut Self {
        let mut d = s.as_bytes().to_vec();
        if d.len() % 2 == 1 {
            d.push(0);
        }
        self.rec(rtype, 6, &d)
    }

    fn i16_rec(&mut self, rtype: u8, v: &[i16]) -> &mut Self {
        let d: Vec<u8> = v.iter().flat_map(|x| x.to_be_bytes()).collect();
        self.rec(rtype, 2, &d)
    }

    fn xy(&mut self, pts: &[(i32, i32)]) -> &mut Self {
        let d: Vec<u8> = pts
            .iter()
            .flat_map(|(x, y)| x.to_be_bytes().into_iter().chain(y.to_be_bytes()))
            .collect();
        self.rec(0x10, 3, &d)
    }

    pub fn begin_cell(&mut self, name: &str) -> &mut Self {
        self.rec(0x05, 2, &[0u8; 24]);
        self.str_rec(0x06, name)
    }

    pub fn end_cell(&mut self) -> &mut Self {
        self.rec(0x07, 0, &[])
    }

    /// A BOUNDARY (closing point added).
    pub fn polygon(&mut self, layer: i16, pts: &[(i32, i32)]) -> &mut Self {
        self.rec(0x08, 0, &[]);
        self.i16_rec(0x0D, &[layer]);
        self.i16_rec(0x0E, &[0]);
        let mut p = pts.to_vec();
        p.push(pts[0]);
        self.xy(&p);
        self.rec(0x11, 0, &[])
    }

    fn strans(&mut self, xf: Xf) {
        if xf.reflect || xf.mag.is_some() || xf.angle.is_some() {
            let bits: u16 = if xf.reflect { 0x8000 } else { 0 };
            self.rec(0x1A, 1, &bits.to_be_bytes());
            if let Some(m) = xf.mag {
                self.rec(0x1B, 5, &real8(m));
            }
            if let Some(a) = xf.angle {
                self.rec(0x1C, 5, &real8(a));
            }
        }
    }

    pub fn sref(&mut self, name: &str, at: (i32, i32), xf: Xf) -> &mut Self {
        self.rec(0x0A, 0, &[]);
        self.str_rec(0x12, name);
        self.strans(xf);
        self.xy(&[at]);
        self.rec(0x11, 0, &[])
    }

    /// AREF of `cols x rows` with pitch vectors `dc`, `dr`.
    #[allow(clippy::too_many_arguments)]
    pub fn aref(
        &mut self,
        name: &str,
        at: (i32, i32),
        cols: i16,
        rows: i16,
        dc: (i32, i32),
        dr: (i32, i32),
        xf: Xf,
    ) -> &mut Self {
        self.rec(0x0B, 0, &[]);
        self.str_rec(0x12, name);
        self.strans(xf);
        self.i16_rec(0x13, &[cols, rows]);
        let c = (at.0 + cols as i32 * dc.0, at.1 + cols as i32 * dc.1);
        let r = (at.0 + rows as i32 * dr.0, at.1 + rows as i32 * dr.1);
        self.xy(&[at, c, r]);
        self.rec(0x11, 0, &[])
    }

    pub fn finish(mut self) -> Vec<u8> {
        self.rec(0x04, 0, &[]);
        self.bytes
    }
}

/// The vertices of an `n`-gon of equal area to a circle of diameter `d_dbu`, centred at 0,
/// rounded to integers (the way a post cell is drawn).
pub fn post_polygon(d_dbu: f64, n: usize) -> Vec<(i32, i32)> {
    let r = d_dbu / 2.0;
    let th = 2.0 * std::f64::consts::PI / n as f64;
    let rc = r * (std::f64::consts::PI / (n as f64 / 2.0 * th.sin())).sqrt();
    (0..n)
        .map(|k| {
            let a = (k as f64 + 0.5) * th;
            ((rc * a.cos()).round() as i32, (rc * a.sin()).round() as i32)
        })
        .collect()
}
