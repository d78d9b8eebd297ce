//! Numbers as the CSV files write them: the shortest digits that parse back to the same
//! `f64`, in plain decimal for ordinary magnitudes (`100`, `0`, `531.8`, `-0.000125`) and
//! with an exponent only for very small or very large ones (`1.5e-12`, `2e20`).
//!
//! Spreadsheets, awk and pandas read both forms; the plain form is what a person expects
//! for a speed or a force, and Rust's `{:e}` (the former format: `5.318e2`, `0e0`) is not.
//! The digits come from `zmij` (dtolnay's port of Zverovich's Schubfach-based algorithm:
//! shortest round trip, no allocation, about twice as fast as `ryu`, which matters
//! because formatting is most of the cost of writing a time series). It already uses
//! plain decimal for 1e-5 <= |x| < 1e16 and an exponent outside; here its `.0` on whole
//! numbers is dropped (`100.0` → `100`, still an exact `f64` to any reader) and the `+`
//! of positive exponents (`1e+30` → `1e30`, the spelling of Rust, ryu and the former
//! files).

/// Reusable scratch space for [`NumberBuffer::format`]: one per writer, so that writing a
/// number never allocates.
pub struct NumberBuffer {
    digits: zmij::Buffer,
    /// Room for a number without the `+` of its exponent.
    trimmed: [u8; 32],
}

impl Default for NumberBuffer {
    fn default() -> Self {
        NumberBuffer {
            digits: zmij::Buffer::new(),
            trimmed: [0; 32],
        }
    }
}

impl NumberBuffer {
    pub fn new() -> NumberBuffer {
        NumberBuffer::default()
    }

    /// `v` in the CSV number format; `NaN`, `inf` and `-inf` for the non-finite values
    /// (the spellings pandas, NumPy and Rust parse).
    #[inline]
    pub fn format(&mut self, v: f64) -> &str {
        let s = self.digits.format(v);
        // Only |v| >= 1e16 has a positive exponent; test the value, not the text, so
        // that ordinary numbers pay nothing for it.
        if v.abs() >= 1e16 && v.is_finite() {
            let Some(plus) = s.find("e+") else {
                return s;
            };
            let b = s.as_bytes();
            let n = b.len() - 1;
            self.trimmed[..plus + 1].copy_from_slice(&b[..=plus]);
            self.trimmed[plus + 1..n].copy_from_slice(&b[plus + 2..]);
            // Only ASCII bytes of a valid str were moved.
            return std::str::from_utf8(&self.trimmed[..n]).unwrap_or_default();
        }
        s.strip_suffix(".0").unwrap_or(s)
    }
}

/// `v` in the CSV number format, as a new string (for the few numbers outside the
/// per-row paths, e.g. the jump values of a sweep).
pub fn format_number(v: f64) -> String {
    NumberBuffer::new().format(v).to_owned()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn ordinary_numbers_are_plain_decimals() {
        for (v, s) in [
            (100.0, "100"),
            (0.0, "0"),
            (-0.0, "-0"),
            (531.8, "531.8"),
            (-0.000125, "-0.000125"),
            (1e-5, "0.00001"),
            (3700.0, "3700"),
            (1.0248956405301904e-4, "0.00010248956405301904"),
            (1.8e8, "180000000"),
            (123456789012345.0, "123456789012345"),
            (1.5e-12, "1.5e-12"),
            (9.9e-6, "9.9e-6"),
            (1e30, "1e30"),
            (-2.5e20, "-2.5e20"),
            (5e-324, "5e-324"),
            (f64::MAX, "1.7976931348623157e308"),
            (f64::NAN, "NaN"),
            (f64::INFINITY, "inf"),
            (f64::NEG_INFINITY, "-inf"),
        ] {
            assert_eq!(format_number(v), s, "{v:e}");
        }
    }

    /// The format rule, checked on the text: plain decimal in the moderate range, an
    /// exponent only outside it, never a trailing `.0`.
    fn check_shape(v: f64, s: &str) {
        let a = v.abs();
        assert!(!s.ends_with(".0"), "{s}");
        if v.is_finite() && (a == 0.0 || (1e-5..1e15).contains(&a)) {
            assert!(!s.contains('e'), "{v:e} written as {s}");
        }
        if v.is_finite() && a != 0.0 && !(1e-5..1e16).contains(&a) {
            assert!(s.contains('e'), "{v:e} written as {s}");
        }
    }

    fn check_round_trip(v: f64) {
        let s = format_number(v);
        let back: f64 = s
            .parse()
            .unwrap_or_else(|e| panic!("`{s}` does not parse: {e}"));
        if v.is_nan() {
            assert!(back.is_nan(), "{s}");
        } else {
            assert_eq!(back.to_bits(), v.to_bits(), "{v:e} written as {s}");
        }
        check_shape(v, &s);
    }

    /// A million values from a fixed generator, half of them in the magnitudes a run
    /// writes: many more than the property tests below, at no cost in run time.
    #[test]
    fn a_million_values_round_trip() {
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        for i in 0..1_000_000 {
            let bits = next();
            let v = if i % 2 == 0 {
                f64::from_bits(bits)
            } else {
                let m = (bits >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                m * 10f64.powi((bits % 40) as i32 - 20)
            };
            check_round_trip(v);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(20_000))]

        /// Any bit pattern: subnormals, huge exponents, NaN payloads, signed zeros.
        #[test]
        fn every_f64_round_trips(bits in any::<u64>()) {
            check_round_trip(f64::from_bits(bits));
        }

        /// Values of the magnitudes a simulation writes (1e-12 .. 1e9), where the plain
        /// form is used and the digits are the risky part.
        #[test]
        fn simulation_magnitudes_round_trip(m in -1.0f64..1.0, e in -12i32..10) {
            check_round_trip(m * 10f64.powi(e));
        }

        /// Whole numbers (counters, speeds in rpm) are written without a fraction.
        #[test]
        fn whole_numbers_have_no_fraction(n in -1_000_000_000_000i64..1_000_000_000_000) {
            prop_assert_eq!(format_number(n as f64), n.to_string());
        }
    }
}
