//! The modification/access timestamp written into BGNLIB and BGNSTR records, parsed from
//! `YYYY-MM-DDTHH:MM:SS`. Callers set it (default fixed), so equal inputs give equal bytes.

use crate::error::{Error, Result};

/// A calendar timestamp (UTC, no time zone in GDSII).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GdsTime {
    pub year: i16,
    pub month: i16,
    pub day: i16,
    pub hour: i16,
    pub minute: i16,
    pub second: i16,
}

impl GdsTime {
    /// Parse `YYYY-MM-DDTHH:MM:SS` (a space instead of `T` is accepted).
    pub fn parse(text: &str) -> Result<Self> {
        let bad = || {
            Error::input(
                "--timestamp",
                "timestamp",
                format!(
                    "`{text}` is not a date and time YYYY-MM-DDTHH:MM:SS (a real calendar day)"
                ),
            )
        };
        let t = text.trim();
        if t.len() != 19 {
            return Err(bad());
        }
        let b = t.as_bytes();
        if b[4] != b'-'
            || b[7] != b'-'
            || !(b[10] == b'T' || b[10] == b' ')
            || b[13] != b':'
            || b[16] != b':'
        {
            return Err(bad());
        }
        let num =
            |r: std::ops::Range<usize>| -> Result<i16> { t[r].parse::<i16>().map_err(|_| bad()) };
        let g = GdsTime {
            year: num(0..4)?,
            month: num(5..7)?,
            day: num(8..10)?,
            hour: num(11..13)?,
            minute: num(14..16)?,
            second: num(17..19)?,
        };
        let leap = g.year % 4 == 0 && (g.year % 100 != 0 || g.year % 400 == 0);
        let days = match g.month {
            2 if leap => 29,
            2 => 28,
            4 | 6 | 9 | 11 => 30,
            _ => 31,
        };
        if !(1..=12).contains(&g.month)
            || !(1..=days).contains(&g.day)
            || !(0..=23).contains(&g.hour)
            || !(0..=59).contains(&g.minute)
            || !(0..=60).contains(&g.second)
        {
            return Err(bad());
        }
        Ok(g)
    }

    /// The six GDS integers.
    pub fn fields(&self) -> [i16; 6] {
        [
            self.year,
            self.month,
            self.day,
            self.hour,
            self.minute,
            self.second,
        ]
    }

    /// `YYYY-MM-DD` for labels.
    pub fn date(&self) -> String {
        format!("{:04}-{:02}-{:02}", self.year, self.month, self.day)
    }

    /// `YYYY-MM-DDTHH:MM:SS`.
    pub fn iso(&self) -> String {
        format!(
            "{}T{:02}:{:02}:{:02}",
            self.date(),
            self.hour,
            self.minute,
            self.second
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_and_print() {
        let t = GdsTime::parse("2026-12-13T11:50:07").unwrap();
        assert_eq!(t.fields(), [2026, 12, 13, 11, 50, 7]);
        assert_eq!(t.iso(), "2026-12-13T11:50:07");
        assert!(GdsTime::parse("2026-13-01T00:00:00").is_err());
        assert!(GdsTime::parse("yesterday").is_err());
    }
}
