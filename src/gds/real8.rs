//! GDSII 8-byte reals (excess-64, base-16 exponent, 56-bit mantissa), the one codec the reader
//! and the writer share, converted exactly: an
//! IEEE f64 has 53 mantissa bits, so after a shift of at most 3 bits to align the exponent to a
//! multiple of 4 it fits the 56-bit GDS mantissa without rounding.

use crate::error::{Error, Result};

/// Encode `v` as a GDSII 8-byte real (big-endian bytes).
pub fn encode(v: f64) -> Result<[u8; 8]> {
    if v == 0.0 {
        return Ok([0; 8]);
    }
    if !v.is_finite() {
        return Err(Error::numerical(
            "gds",
            format!("GDS real: {v} is not finite"),
        ));
    }
    let bits = v.abs().to_bits();
    let exp2 = ((bits >> 52) & 0x7ff) as i32;
    if exp2 == 0 {
        return Err(Error::numerical(
            "gds",
            format!("GDS real: {v} is subnormal"),
        ));
    }
    // |v| = mant * 2^e2 with mant in [2^52, 2^53).
    let mant = (bits & ((1u64 << 52) - 1)) | (1u64 << 52);
    let e2 = exp2 - 1075;
    // |v| = m56 * 2^(4 e16 - 56), m56 in [2^52, 2^56): choose the shift s in 0..4.
    let s = (e2 + 56).rem_euclid(4);
    let e16 = (e2 + 56 - s) / 4;
    let m56 = mant << s;
    let biased = e16 + 64;
    if !(0..=127).contains(&biased) {
        return Err(Error::numerical(
            "gds",
            format!("GDS real: {v} is out of the representable range"),
        ));
    }
    let sign = if v < 0.0 { 0x80u64 } else { 0 };
    Ok((((sign | biased as u64) << 56) | m56).to_be_bytes())
}

/// Decode a GDSII 8-byte real.
pub fn decode(bytes: [u8; 8]) -> f64 {
    let u = u64::from_be_bytes(bytes);
    let m56 = u & 0x00ff_ffff_ffff_ffff;
    if m56 == 0 {
        return 0.0;
    }
    let e16 = ((u >> 56) & 0x7f) as i32 - 64;
    let mag = m56 as f64 * 2f64.powi(4 * e16 - 56);
    if u >> 63 == 1 {
        -mag
    } else {
        mag
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_bytes() {
        // 1e-3 (f64) = 0x10624DD2F1A9FC * 2^-62 = 0.256 * 16^-2: exponent 62 = 0x3E, and the
        // 56-bit mantissa 0x10624DD2F1A9FC << 2 exactly.
        assert_eq!(
            encode(1e-3).unwrap(),
            [0x3E, 0x41, 0x89, 0x37, 0x4B, 0xC6, 0xA7, 0xF0]
        );
        // 1e-9 = 0x112E0BE826D695 * 2^-82 = 0.268 * 16^-7: exponent 57 = 0x39, mantissa << 2.
        assert_eq!(
            encode(1e-9).unwrap(),
            [0x39, 0x44, 0xB8, 0x2F, 0xA0, 0x9B, 0x5A, 0x54]
        );
        assert_eq!(encode(1.0).unwrap(), [0x41, 0x10, 0, 0, 0, 0, 0, 0]);
        assert_eq!(encode(-90.0).unwrap(), [0xC2, 0x5A, 0, 0, 0, 0, 0, 0]);
        assert_eq!(encode(0.0).unwrap(), [0; 8]);
    }

    #[test]
    fn round_trip_exact() {
        for v in [
            1e-3, 1e-9, 2e-9, 5e-4, 90.0, 180.0, 270.0, -1.5, 1e30, 3.3e-70, 0.1,
        ] {
            let b = encode(v).unwrap();
            assert_eq!(decode(b), v, "{v}");
            // Cross-check with gds21's decoder.
            assert_eq!(gds21::GdsFloat64::decode(u64::from_be_bytes(b)), v, "{v}");
        }
        assert_eq!(decode([0xC1, 0x20, 0, 0, 0, 0, 0, 0]), -2.0);
        assert!(encode(1e80).is_err());
        assert!(encode(f64::NAN).is_err());
    }
}
