//! Source positions inside TOML values: from an offset in a decoded string back to the file, and from a
//! key path to the span of its value.

use std::ops::Range;

/// Maps a byte offset in the decoded value of the TOML string whose raw token (quotes included) starts at
/// `token_start` in `text`, to the byte offset in `text`. Handles the four TOML string forms and escapes.
pub fn string_offset(text: &str, token: Range<usize>, decoded: usize) -> usize {
    let Some(raw) = text.get(token.clone()) else {
        return token.start;
    };
    let (open, literal) = if raw.starts_with("'''") {
        (3, true)
    } else if raw.starts_with("\"\"\"") {
        (3, false)
    } else if raw.starts_with('\'') {
        (1, true)
    } else if raw.starts_with('"') {
        (1, false)
    } else {
        return token.start;
    };
    let mut pos = open;
    // A newline right after a multi-line opening delimiter is not part of the value.
    if open == 3 {
        if raw[pos..].starts_with("\r\n") {
            pos += 2;
        } else if raw[pos..].starts_with('\n') {
            pos += 1;
        }
    }
    if literal {
        return token.start + (pos + decoded).min(raw.len());
    }
    let bytes = raw.as_bytes();
    let mut produced = 0;
    while pos < raw.len() {
        let line_continuation = bytes[pos] == b'\\'
            && pos + 1 < raw.len()
            && matches!(bytes[pos + 1], b' ' | b'\t' | b'\n' | b'\r');
        if produced >= decoded && !line_continuation {
            break;
        }
        if bytes[pos] == b'\\' && pos + 1 < raw.len() {
            let next = bytes[pos + 1];
            let (raw_len, out_len) = match next {
                b'u' => (6, decoded_char_len(raw.get(pos + 2..pos + 6))),
                b'U' => (10, decoded_char_len(raw.get(pos + 2..pos + 10))),
                b' ' | b'\t' | b'\n' | b'\r' => {
                    // Line-ending backslash: the newline and all following whitespace vanish.
                    let mut j = pos + 1;
                    while j < raw.len() && bytes[j].is_ascii_whitespace() {
                        j += 1;
                    }
                    (j - pos, 0)
                }
                _ => (2, 1),
            };
            pos += raw_len;
            produced += out_len;
        } else {
            let c_len = raw[pos..].chars().next().map_or(1, char::len_utf8);
            pos += c_len;
            produced += c_len;
        }
    }
    token.start + pos.min(raw.len())
}

fn decoded_char_len(hex: Option<&str>) -> usize {
    hex.and_then(|h| u32::from_str_radix(h, 16).ok())
        .and_then(char::from_u32)
        .map_or(1, char::len_utf8)
}

/// Span of the value at `path` (table keys from the document root), if present.
pub fn value_span(text: &str, path: &[&str]) -> Option<Range<usize>> {
    let doc = toml::de::DeTable::parse(text).ok()?;
    let mut table = doc.get_ref();
    let mut span = None;
    for (i, key) in path.iter().enumerate() {
        let (_, value) = table.iter().find(|(k, _)| k.get_ref().as_ref() == *key)?;
        span = Some(value.span());
        if i + 1 < path.len() {
            match value.get_ref() {
                toml::de::DeValue::Table(t) => table = t,
                _ => return None,
            }
        }
    }
    span
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_inside_each_string_form() {
        let text = r#"a = 'F r4 & x'"#;
        let token = 4..text.len();
        assert_eq!(&text[string_offset(text, token, 2)..][..2], "r4");

        let text = r#"a = "\u00e9 & F r4""#;
        let token = 4..text.len();
        // "é & F r4": r4 starts at decoded byte 7 (é is 2 bytes).
        assert_eq!(&text[string_offset(text, token, 7)..][..2], "r4");

        let text = "a = '''\nF r4'''";
        let token = 4..text.len();
        assert_eq!(&text[string_offset(text, token, 2)..][..2], "r4");

        let text = "a = \"\"\"\nF \\\n   r4\"\"\"";
        let token = 4..text.len();
        // Decoded: "F r4"
        assert_eq!(&text[string_offset(text, token, 2)..][..2], "r4");
    }

    #[test]
    fn key_paths_find_nested_values() {
        let text = "[planner]\nseed = 3\n[planner.bitrrt]\nrange = -1.0\n";
        let span = value_span(text, &["planner", "bitrrt", "range"]).expect("found");
        assert_eq!(&text[span], "-1.0");
        assert!(value_span(text, &["planner", "nothing"]).is_none());
    }
}
