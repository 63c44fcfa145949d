//! Decimal seconds (as written in the files) to integer nanoseconds, exactly.

/// Parses `"1248444189.599"` or `"0.973"` to nanoseconds without going through f64, so stamps
/// are exact. Refuses signs, exponents, more than 9 fraction digits and overflow.
pub fn parse_seconds_ns(text: &str) -> Result<u64, String> {
    let (int_part, frac_part) = match text.split_once('.') {
        Some((i, f)) => (i, f),
        None => (text, ""),
    };
    let digits = |s: &str| s.bytes().all(|b| b.is_ascii_digit());
    if int_part.is_empty() && frac_part.is_empty()
        || !digits(int_part)
        || !digits(frac_part)
        || frac_part.len() > 9
    {
        return Err(format!(
            "time {text:?} is not non-negative decimal seconds (at most 9 decimals)"
        ));
    }
    let seconds: u64 = if int_part.is_empty() {
        0
    } else {
        int_part
            .parse()
            .map_err(|_| format!("time {text:?} is out of range"))?
    };
    let mut frac_ns: u64 = 0;
    for (k, b) in frac_part.bytes().enumerate() {
        frac_ns += u64::from(b - b'0') * 10u64.pow(8 - k as u32);
    }
    seconds
        .checked_mul(1_000_000_000)
        .and_then(|ns| ns.checked_add(frac_ns))
        .ok_or_else(|| format!("time {text:?} is out of range"))
}

/// Shifts a stamp by a signed offset in seconds, saturating at zero.
pub fn shift_ns(stamp_ns: u64, offset_s: f64) -> u64 {
    let offset_ns = (offset_s * 1e9).round() as i64;
    if offset_ns >= 0 {
        stamp_ns.saturating_add(offset_ns as u64)
    } else {
        stamp_ns.saturating_sub(offset_ns.unsigned_abs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_decimal_seconds() {
        assert_eq!(
            parse_seconds_ns("1248444189.599"),
            Ok(1_248_444_189_599_000_000)
        );
        assert_eq!(parse_seconds_ns("0.973"), Ok(973_000_000));
        assert_eq!(parse_seconds_ns("12"), Ok(12_000_000_000));
        assert_eq!(parse_seconds_ns(".5"), Ok(500_000_000));
        assert!(parse_seconds_ns("-1.0").is_err());
        assert!(parse_seconds_ns("1e3").is_err());
        assert!(parse_seconds_ns("1.0000000001").is_err());
        assert!(parse_seconds_ns("").is_err());
        assert!(parse_seconds_ns(".").is_err());
    }

    #[test]
    fn shifts_both_ways() {
        assert_eq!(shift_ns(1_000_000_000, 0.2), 1_200_000_000);
        assert_eq!(shift_ns(1_000_000_000, -0.05), 950_000_000);
        assert_eq!(shift_ns(10, -1.0), 0);
    }
}
