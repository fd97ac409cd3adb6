//! Small text helpers for the views: display width, truncation with "…", number formats.

use ratatui::text::Span;

/// The ellipsis that marks truncated text.
pub const ELLIPSIS: char = '…';

/// Display width of a string in terminal columns.
pub fn width(s: &str) -> usize {
    Span::raw(s).width()
}

/// Display width of one character in terminal columns.
fn char_width(c: char) -> usize {
    let mut buf = [0u8; 4];
    width(c.encode_utf8(&mut buf))
}

/// `s` cut to at most `max` columns; a cut string ends with "…".
pub fn truncate(s: &str, max: usize) -> String {
    if width(s) <= max {
        return s.to_string();
    }
    if max == 0 {
        return String::new();
    }
    let mut out = String::new();
    let mut used = 0;
    for c in s.chars() {
        let w = char_width(c);
        if used + w > max - 1 {
            break;
        }
        out.push(c);
        used += w;
    }
    // "Iron…", not "Iron …".
    out.truncate(out.trim_end().len());
    out.push(ELLIPSIS);
    out
}

/// `s` cut to at most `max` columns keeping its end ("…/archives/troy"), for paths.
pub fn truncate_start(s: &str, max: usize) -> String {
    if width(s) <= max {
        return s.to_string();
    }
    if max == 0 {
        return String::new();
    }
    let mut tail: Vec<char> = Vec::new();
    let mut used = 0;
    for c in s.chars().rev() {
        let w = char_width(c);
        if used + w > max - 1 {
            break;
        }
        tail.push(c);
        used += w;
    }
    let mut out = String::with_capacity(tail.len() + 3);
    out.push(ELLIPSIS);
    out.extend(tail.into_iter().rev());
    out
}

/// `s` padded with spaces (or truncated) to exactly `cols` columns.
pub fn fit(s: &str, cols: usize) -> String {
    let mut out = truncate(s, cols);
    let w = width(&out);
    out.extend(std::iter::repeat_n(' ', cols.saturating_sub(w)));
    out
}

/// Greedy word wrap of `s` into lines of at most `cols` columns (over-long words are cut).
pub fn wrap(s: &str, cols: usize) -> Vec<String> {
    let cols = cols.max(1);
    let mut lines = Vec::new();
    for paragraph in s.lines() {
        let mut line = String::new();
        let mut used = 0;
        for word in paragraph.split_whitespace() {
            let w = width(word);
            if used > 0 && used + 1 + w > cols {
                lines.push(std::mem::take(&mut line));
                used = 0;
            }
            if used > 0 {
                line.push(' ');
                used += 1;
            }
            if w > cols {
                let cut = truncate(word, cols.saturating_sub(used));
                used += width(&cut);
                line.push_str(&cut);
            } else {
                line.push_str(word);
                used += w;
            }
        }
        lines.push(line);
    }
    if lines.is_empty() {
        lines.push(String::new());
    }
    lines
}

/// An integer with thousands separators: `152340` → `"152,340"`.
pub fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::with_capacity(digits.len() + digits.len() / 3);
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// A count in at most four characters: `950`, `1.5k`, `152k`, `2.3M`.
pub fn compact(n: u64) -> String {
    const UNITS: [(u64, &str); 3] = [(1_000_000_000, "G"), (1_000_000, "M"), (1_000, "k")];
    for (scale, suffix) in UNITS {
        if n >= scale {
            let v = n as f64 / scale as f64;
            return if v < 9.95 {
                format!("{v:.1}{suffix}")
            } else {
                format!("{:.0}{suffix}", v.round())
            };
        }
    }
    n.to_string()
}

/// A length in millimetres with one decimal.
pub fn mm(v: f64) -> String {
    format!("{v:.1}")
}

/// A real number with thousands separators and no decimals (`48213.7` → `"48,214"`).
pub fn rounded(v: f64) -> String {
    if !v.is_finite() {
        return v.to_string();
    }
    let sign = if v < 0.0 { "-" } else { "" };
    format!("{sign}{}", thousands(v.abs().round() as u64))
}

/// A real number with at most `decimals` decimals, without trailing zeros (`0.25`, `2`).
pub fn trimmed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// The first `n` characters of a hash (or the whole of a shorter one).
pub fn short_hash(s: &str, n: usize) -> &str {
    match s.char_indices().nth(n) {
        Some((i, _)) => &s[..i],
        None => s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncation_marks_the_cut() {
        assert_eq!(truncate("KER-2023-0145", 20), "KER-2023-0145");
        assert_eq!(truncate("KER-2023-0145", 8), "KER-202…");
        assert_eq!(width(&truncate("KER-2023-0145", 8)), 8);
        assert_eq!(truncate("abc", 0), "");
        assert_eq!(truncate("abc", 1), "…");
        assert_eq!(truncate_start("/home/a/archives/troy", 12), "…chives/troy");
        assert_eq!(width(&truncate_start("/home/a/archives/troy", 12)), 12);
        assert_eq!(fit("ab", 4), "ab  ");
        assert_eq!(fit("abcdef", 4), "abc…");
        assert_eq!(truncate("Iron Age", 6), "Iron…");
        assert_eq!(fit("Iron Age", 6), "Iron… ");
    }

    #[test]
    fn wide_characters_count_double() {
        assert_eq!(width("陶器"), 4);
        assert_eq!(truncate("陶器片", 5), "陶器…");
    }

    #[test]
    fn wrapping_respects_width() {
        let lines = wrap("a rim sherd with incised decoration below the rim", 16);
        assert!(lines.iter().all(|l| width(l) <= 16), "{lines:?}");
        assert_eq!(
            lines.join(" "),
            "a rim sherd with incised decoration below the rim"
        );
        assert_eq!(wrap("", 10), vec![String::new()]);
        assert!(
            wrap("supercalifragilistic", 8)
                .iter()
                .all(|l| width(l) <= 8)
        );
    }

    #[test]
    fn numbers() {
        assert_eq!(thousands(0), "0");
        assert_eq!(thousands(999), "999");
        assert_eq!(thousands(152_340), "152,340");
        assert_eq!(thousands(1_234_567), "1,234,567");
        assert_eq!(compact(950), "950");
        assert_eq!(compact(1_520), "1.5k");
        assert_eq!(compact(152_340), "152k");
        assert_eq!(compact(9_990), "10k");
        assert_eq!(compact(2_300_000), "2.3M");
        assert_eq!(rounded(48_213.7), "48,214");
        assert_eq!(short_hash("0123456789abcdef", 12), "0123456789ab");
        assert_eq!(short_hash("ab", 12), "ab");
        assert_eq!(trimmed(0.264_583, 4), "0.2646");
        assert_eq!(trimmed(2.0, 4), "2");
        assert_eq!(trimmed(0.5, 4), "0.5");
    }
}
