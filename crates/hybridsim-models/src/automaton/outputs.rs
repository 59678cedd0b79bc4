//! Named outputs of JSON automata (`outputs`, and per mode
//! `modes[i].outputs`): expressions of `t`, the state and the parameters,
//! written to the trajectory and drawn, and usable in flows, guards and
//! resets. An expression that reads an output reads its definition in the
//! mode at hand: the name is replaced by the definition in parentheses
//! before compiling ([`inline`]), so the values, derivatives and interval
//! enclosures of the result are those of the written-out expression, with
//! nothing evaluated twice at run time that was not written twice.

use std::borrow::Cow;

/// `text` with every name that `def` defines (and that is not called as a
/// function) replaced by `(definition)`. Numbers, including exponents such
/// as `1e5`, are copied as they are.
pub fn inline<'a>(text: &'a str, def: &dyn Fn(&str) -> Option<&'a str>) -> Cow<'a, str> {
    let chars: Vec<(usize, char)> = text.char_indices().collect();
    let mut out = String::with_capacity(text.len());
    let mut changed = false;
    let mut k = 0;
    while k < chars.len() {
        let (start, c) = chars[k];
        if c.is_ascii_digit() || c == '.' {
            // A number with its exponent: `e5` in `1e5` is no name.
            let mut j = k;
            while j < chars.len() && (chars[j].1.is_ascii_digit() || chars[j].1 == '.') {
                j += 1;
            }
            if j < chars.len() && (chars[j].1 == 'e' || chars[j].1 == 'E') {
                let mut e = j + 1;
                if e < chars.len() && (chars[e].1 == '+' || chars[e].1 == '-') {
                    e += 1;
                }
                if e < chars.len() && chars[e].1.is_ascii_digit() {
                    j = e;
                    while j < chars.len() && chars[j].1.is_ascii_digit() {
                        j += 1;
                    }
                }
            }
            let end = chars.get(j).map_or(text.len(), |c| c.0);
            out.push_str(&text[start..end]);
            k = j;
        } else if c.is_alphabetic() || c == '_' {
            let mut j = k;
            while j < chars.len() && (chars[j].1.is_alphanumeric() || chars[j].1 == '_') {
                j += 1;
            }
            let end = chars.get(j).map_or(text.len(), |c| c.0);
            let word = &text[start..end];
            let called = text[end..].trim_start().starts_with('(');
            match def(word) {
                Some(d) if !called => {
                    out.push('(');
                    out.push_str(d);
                    out.push(')');
                    changed = true;
                }
                _ => out.push_str(word),
            }
            k = j;
        } else {
            out.push(c);
            k += 1;
        }
    }
    if changed {
        Cow::Owned(out)
    } else {
        Cow::Borrowed(text)
    }
}

#[cfg(test)]
mod tests {
    use super::inline;

    #[test]
    fn names_are_replaced_and_numbers_and_calls_are_not() {
        let def = |n: &str| match n {
            "q" => Some("k * h"),
            "e" => Some("2"),
            _ => None,
        };
        assert_eq!(inline("q + 1e5 * q2 - q(1)", &def), "(k * h) + 1e5 * q2 - q(1)");
        assert_eq!(inline("1.5E-3*q", &def), "1.5E-3*(k * h)");
        assert_eq!(inline("e", &def), "(2)");
        assert!(matches!(inline("h - 1", &def), std::borrow::Cow::Borrowed(_)));
    }
}
