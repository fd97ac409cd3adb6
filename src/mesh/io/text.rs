//! Text helpers shared by the ascii readers: a fast, correctly rounded float parser, an
//! integer parser, and a whitespace tokenizer that knows its line number.

/// Exact powers of ten representable in an `f64`.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// Parse a decimal floating point number (`-1.25`, `3e-4`, `.5`, `nan`, `inf`).
///
/// Numbers with at most 19 significant digits, a mantissa below 2^53 and a decimal exponent
/// within ±22 are computed exactly (one correctly rounded multiplication or division by an
/// exact power of ten); everything else falls back to `str::parse`, so the result is always
/// the correctly rounded value. Returns `None` when the token is not a number.
pub(crate) fn parse_f64(tok: &[u8]) -> Option<f64> {
    fast_f64(tok).or_else(|| std::str::from_utf8(tok).ok()?.parse::<f64>().ok())
}

/// Split a plain decimal number into sign, mantissa (at most 19 significant digits) and
/// decimal exponent; `None` for anything else (left to `str::parse`).
fn decompose(tok: &[u8]) -> Option<(bool, u64, i64)> {
    let (neg, rest) = match tok.first()? {
        b'-' => (true, &tok[1..]),
        b'+' => (false, &tok[1..]),
        _ => (false, tok),
    };
    let mut mantissa: u64 = 0;
    let mut digits = 0u32; // significant digits taken into the mantissa
    let mut any_digit = false;
    let mut exp: i64 = 0;
    let mut i = 0;
    while let Some(&c) = rest.get(i) {
        if !c.is_ascii_digit() {
            break;
        }
        any_digit = true;
        if mantissa != 0 || c != b'0' {
            if digits >= 19 {
                return None;
            }
            mantissa = mantissa * 10 + u64::from(c - b'0');
            digits += 1;
        }
        i += 1;
    }
    if rest.get(i) == Some(&b'.') {
        i += 1;
        while let Some(&c) = rest.get(i) {
            if !c.is_ascii_digit() {
                break;
            }
            any_digit = true;
            if mantissa != 0 || c != b'0' {
                if digits >= 19 {
                    return None;
                }
                mantissa = mantissa * 10 + u64::from(c - b'0');
                digits += 1;
            }
            exp -= 1;
            i += 1;
        }
    }
    if !any_digit {
        return None;
    }
    if let Some(&c) = rest.get(i)
        && (c == b'e' || c == b'E')
    {
        i += 1;
        let eneg = match rest.get(i) {
            Some(b'-') => {
                i += 1;
                true
            }
            Some(b'+') => {
                i += 1;
                false
            }
            _ => false,
        };
        let start = i;
        let mut e: i64 = 0;
        while let Some(&c) = rest.get(i) {
            if !c.is_ascii_digit() {
                break;
            }
            if e < 100_000 {
                e = e * 10 + i64::from(c - b'0');
            }
            i += 1;
        }
        if i == start {
            return None;
        }
        exp += if eneg { -e } else { e };
    }
    if i != rest.len() {
        return None;
    }
    Some((neg, mantissa, exp))
}

fn fast_f64(tok: &[u8]) -> Option<f64> {
    let (neg, mantissa, exp) = decompose(tok)?;
    if mantissa > (1u64 << 53) {
        return None;
    }
    let m = mantissa as f64;
    let v = if mantissa == 0 {
        0.0
    } else if (0..=22).contains(&exp) {
        m * POW10[exp as usize]
    } else if (-22..0).contains(&exp) {
        m / POW10[(-exp) as usize]
    } else {
        return None;
    };
    Some(if neg { -v } else { v })
}

/// Exact powers of ten representable in an `f32`.
const POW10_F32: [f32; 11] = [1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10];

/// Parse a decimal number straight to the nearest `f32` (no double rounding through `f64`);
/// same fast path idea as [`parse_f64`] with the `f32` limits (mantissa below 2^24, exponent
/// within ±10).
pub(crate) fn parse_f32(tok: &[u8]) -> Option<f32> {
    if let Some((neg, mantissa, exp)) = decompose(tok)
        && mantissa <= (1u64 << 24)
    {
        let m = mantissa as f32;
        let v = if mantissa == 0 {
            Some(0.0)
        } else if (0..=10).contains(&exp) {
            Some(m * POW10_F32[exp as usize])
        } else if (-10..0).contains(&exp) {
            Some(m / POW10_F32[(-exp) as usize])
        } else {
            None
        };
        if let Some(v) = v {
            return Some(if neg { -v } else { v });
        }
    }
    std::str::from_utf8(tok).ok()?.parse::<f32>().ok()
}

/// Parse a decimal integer with optional sign; `None` on anything else or overflow.
pub(crate) fn parse_i64(tok: &[u8]) -> Option<i64> {
    let (neg, digits) = match tok.first()? {
        b'-' => (true, &tok[1..]),
        b'+' => (false, &tok[1..]),
        _ => (false, tok),
    };
    if digits.is_empty() {
        return None;
    }
    let mut v: i64 = 0;
    for &c in digits {
        if !c.is_ascii_digit() {
            return None;
        }
        v = v.checked_mul(10)?.checked_add(i64::from(c - b'0'))?;
    }
    Some(if neg { -v } else { v })
}

/// Show a token in a message (lossy, shortened).
pub(crate) fn show(tok: &[u8]) -> String {
    let s = String::from_utf8_lossy(&tok[..tok.len().min(40)]).into_owned();
    if tok.len() > 40 { format!("{s}...") } else { s }
}

/// True for the bytes the ascii formats treat as blanks.
#[inline]
pub(crate) fn is_blank(c: u8) -> bool {
    matches!(c, b' ' | b'\t' | b'\r' | b'\n' | 0x0b | 0x0c)
}

/// `data` without a leading UTF-8 byte order mark.
pub(crate) fn strip_bom(data: &[u8]) -> &[u8] {
    data.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(data)
}

/// Whether a sample of a file looks like text: no NUL bytes and almost no control codes.
pub(crate) fn looks_textual(sample: &[u8]) -> bool {
    if sample.contains(&0) {
        return false;
    }
    let control = sample
        .iter()
        .filter(|&&c| c < 0x20 && !is_blank(c) && c != 0x1a)
        .count();
    control * 100 <= sample.len()
}

/// Whether `needle` occurs in `hay`.
pub(crate) fn contains(hay: &[u8], needle: &[u8]) -> bool {
    !needle.is_empty() && hay.windows(needle.len()).any(|w| w == needle)
}

/// A whitespace tokenizer over text that knows the 1-based line of the token it returned.
pub(crate) struct Tokens<'a> {
    data: &'a [u8],
    pos: usize,
    /// Line of the next unread byte.
    cur_line: u64,
    /// Line of the token last returned.
    line: u64,
}

impl<'a> Tokens<'a> {
    /// Tokens of `data`, whose first byte is on line `first_line`.
    pub(crate) fn new(data: &'a [u8], first_line: u64) -> Self {
        Tokens {
            data,
            pos: 0,
            cur_line: first_line,
            line: first_line,
        }
    }

    /// The next token, or `None` at the end of the data.
    pub(crate) fn next_token(&mut self) -> Option<&'a [u8]> {
        while let Some(&c) = self.data.get(self.pos) {
            if !is_blank(c) {
                break;
            }
            if c == b'\n' {
                self.cur_line += 1;
            }
            self.pos += 1;
        }
        let start = self.pos;
        while let Some(&c) = self.data.get(self.pos) {
            if is_blank(c) {
                break;
            }
            self.pos += 1;
        }
        if self.pos == start {
            // At the end: keep the line of the last token (where the data stopped).
            return None;
        }
        self.line = self.cur_line;
        Some(&self.data[start..self.pos])
    }

    /// Skip the rest of the current line (a name after a keyword, which may hold anything).
    pub(crate) fn skip_line(&mut self) {
        while let Some(&c) = self.data.get(self.pos) {
            if c == b'\n' {
                break;
            }
            self.pos += 1;
        }
    }

    /// Line of the token last returned.
    pub(crate) fn line(&self) -> u64 {
        self.line
    }
}

/// Split `data` into lines (without `\n` and a trailing `\r`), each with its 1-based number.
pub(crate) fn lines(data: &[u8]) -> impl Iterator<Item = (u64, &[u8])> {
    data.split(|&b| b == b'\n').enumerate().map(|(i, l)| {
        let l = l.strip_suffix(b"\r").unwrap_or(l);
        (i as u64 + 1, l)
    })
}

/// Split a line into blank-separated tokens.
pub(crate) fn words(line: &[u8]) -> impl Iterator<Item = &[u8]> {
    line.split(|&c| is_blank(c)).filter(|w| !w.is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_match_std() {
        let cases = [
            "0",
            "-0",
            "1",
            "-1.5",
            "3.14159",
            "0.000123",
            "1e10",
            "1E-5",
            "-2.5e+3",
            ".5",
            "5.",
            "123456789012345678",
            "0.1",
            "0.2",
            "0.3",
            "-0.040169",
            "74.009689",
            "1e22",
            "1e23",
            "9007199254740993",
            "1.7976931348623157e308",
            "4.9e-324",
            "0.30000000000000004",
            "12345678901234567890123",
            "+7",
            "00012.5000",
        ];
        for c in cases {
            let want: f64 = c.parse().unwrap();
            let got = parse_f64(c.as_bytes()).unwrap();
            assert_eq!(got.to_bits(), want.to_bits(), "{c}");
        }
        for bad in ["", "-", ".", "1e", "1.2.3", "abc", "1x", "e5", "--1"] {
            assert!(parse_f64(bad.as_bytes()).is_none(), "{bad}");
        }
        assert!(parse_f64(b"nan").unwrap().is_nan());
        assert_eq!(parse_f64(b"-inf"), Some(f64::NEG_INFINITY));
    }

    #[test]
    fn floats_match_std_on_many_values() {
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        for _ in 0..20_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = f64::from_bits(x);
            if !v.is_finite() {
                continue;
            }
            let short = format!("{:.6}", v.clamp(-1e6, 1e6));
            for s in [format!("{v}"), format!("{v:e}"), short] {
                let want: f64 = s.parse().unwrap();
                assert_eq!(
                    parse_f64(s.as_bytes()).map(f64::to_bits),
                    Some(want.to_bits())
                );
            }
        }
    }

    #[test]
    fn f32_parse_matches_std() {
        let mut x: u64 = 0x1234_5678_9abc_def1;
        for _ in 0..20_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = f32::from_bits(x as u32);
            if !v.is_finite() {
                continue;
            }
            for s in [
                format!("{v}"),
                format!("{v:e}"),
                format!("{:.4}", v.clamp(-1e5, 1e5)),
            ] {
                let want: f32 = s.parse().unwrap();
                assert_eq!(
                    parse_f32(s.as_bytes()).map(f32::to_bits),
                    Some(want.to_bits()),
                    "{s}"
                );
            }
        }
        assert_eq!(parse_f32(b"0.1"), Some(0.1f32));
        assert!(parse_f32(b"x").is_none());
    }

    #[test]
    fn integers() {
        assert_eq!(parse_i64(b"-12"), Some(-12));
        assert_eq!(parse_i64(b"+3"), Some(3));
        assert_eq!(parse_i64(b"3.0"), None);
        assert_eq!(parse_i64(b"99999999999999999999"), None);
        assert_eq!(parse_i64(b"-"), None);
    }

    #[test]
    fn tokens_track_lines() {
        let mut t = Tokens::new(b"a b\r\n\n c\n", 5);
        assert_eq!(t.next_token(), Some(&b"a"[..]));
        assert_eq!(t.line(), 5);
        assert_eq!(t.next_token(), Some(&b"b"[..]));
        assert_eq!(t.next_token(), Some(&b"c"[..]));
        assert_eq!(t.line(), 7);
        assert_eq!(t.next_token(), None);
    }
}
