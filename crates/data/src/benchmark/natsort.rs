//! Natural order of file names, as Python's `natsort.natsorted` gives it by default: names split
//! into text and unsigned-integer runs, text compared by code point, numbers by value.

use std::cmp::Ordering;

/// One run of a name: text, or the digits of a number.
#[derive(Debug, PartialEq, Eq)]
enum Run<'a> {
    Text(&'a str),
    Number(&'a str),
}

/// The name as alternating runs beginning with text (empty when the name starts with a digit,
/// as natsort inserts an empty string so that text always meets text).
fn runs(name: &str) -> Vec<Run<'_>> {
    let mut out = Vec::new();
    let mut rest = name;
    let mut want_text = true;
    while !rest.is_empty() || want_text {
        // A text run ends at the first digit, a number run at the first non-digit.
        let split = rest
            .char_indices()
            .find(|(_, c)| c.is_ascii_digit() == want_text)
            .map_or(rest.len(), |(i, _)| i);
        let (run, tail) = rest.split_at(split);
        out.push(if want_text {
            Run::Text(run)
        } else {
            Run::Number(run)
        });
        rest = tail;
        want_text = !want_text;
        if rest.is_empty() {
            break;
        }
    }
    out
}

/// Compares digit strings by value without parsing (any length).
fn cmp_digits(a: &str, b: &str) -> Ordering {
    let (a, b) = (a.trim_start_matches('0'), b.trim_start_matches('0'));
    a.len().cmp(&b.len()).then_with(|| a.cmp(b))
}

/// Natural order of two names (`img_9.jpg` < `img_10.jpg`). Names natsort holds equal
/// (`img_01` and `img_1`) fall back to plain string order, so the result never depends on
/// the order the file system lists them in.
pub fn natural_cmp(a: &str, b: &str) -> Ordering {
    let (ra, rb) = (runs(a), runs(b));
    for (x, y) in ra.iter().zip(&rb) {
        let o = match (x, y) {
            (Run::Text(x), Run::Text(y)) => x.cmp(y),
            (Run::Number(x), Run::Number(y)) => cmp_digits(x, y),
            // Runs alternate from text in both names, so kinds always match position by
            // position; this arm is never reached.
            _ => Ordering::Equal,
        };
        if o != Ordering::Equal {
            return o;
        }
    }
    ra.len().cmp(&rb.len()).then_with(|| a.cmp(b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_by_value_text_by_code_point() {
        let mut names = vec![
            "img_10.jpg",
            "img_9.jpg",
            "img_100.jpg",
            "Thumbs.db",
            "img_09.jpg",
            "10.jpg",
            "a.txt",
            "img_9a.jpg",
        ];
        names.sort_by(|a, b| natural_cmp(a, b));
        // By hand: "10.jpg" starts with a digit, so its first text run is "" and it leads;
        // "Thumbs.db" ('T' = 0x54) before "a.txt" (0x61) before "img_" names; among
        // img_9.jpg and img_09.jpg natsort ties, then plain order puts "img_09" first;
        // ".jpg" (0x2e) < "a.jpg" (0x61) puts img_9.jpg before img_9a.jpg.
        assert_eq!(
            names,
            [
                "10.jpg",
                "Thumbs.db",
                "a.txt",
                "img_09.jpg",
                "img_9.jpg",
                "img_9a.jpg",
                "img_10.jpg",
                "img_100.jpg"
            ]
        );
    }

    #[test]
    fn long_digit_runs_do_not_overflow() {
        assert_eq!(
            natural_cmp("f_99999999999999999999999", "f_100000000000000000000000"),
            Ordering::Less
        );
    }
}
