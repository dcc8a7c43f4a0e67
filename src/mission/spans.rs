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

/// Span of the value at `path` from the document root, if present: table keys, and decimal indices
/// into arrays (`["agents", "1", "camera", "fx"]` is the second `[[agents]]`'s camera's `fx`).
pub fn value_span(text: &str, path: &[&str]) -> Option<Range<usize>> {
    use toml::de::DeValue;
    let doc = toml::de::DeTable::parse(text).ok()?;
    let (first, rest) = path.split_first()?;
    let (_, mut value) = doc
        .get_ref()
        .iter()
        .find(|(k, _)| k.get_ref().as_ref() == *first)?;
    for key in rest {
        value = match value.get_ref() {
            DeValue::Table(t) => t.iter().find(|(k, _)| k.get_ref().as_ref() == *key)?.1,
            DeValue::Array(items) => items.get(key.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    Some(value.span())
}

/// The byte ranges that hold the entry whose key has span `key`, anywhere in the document: the
/// `key = value` text (with a dotted key's prefix and an inline table's separating comma), or a
/// table's header and every entry under it. Blanking them leaves a document without the entry.
pub fn entry_ranges(text: &str, key: &Range<usize>) -> Option<Vec<Range<usize>>> {
    let doc = toml::de::DeTable::parse(text).ok()?;
    let mut out = Vec::new();
    find_entry(text, doc.get_ref(), key, &mut out).then_some(out)
}

fn find_entry(
    text: &str,
    table: &toml::de::DeTable<'_>,
    key: &Range<usize>,
    out: &mut Vec<Range<usize>>,
) -> bool {
    for (k, v) in table.iter() {
        if k.span() == *key {
            entry(text, k.span(), v, out);
            return true;
        }
        let found = match v.get_ref() {
            toml::de::DeValue::Table(t) => find_entry(text, t, key, out),
            toml::de::DeValue::Array(items) => items.iter().any(|item| match item.get_ref() {
                toml::de::DeValue::Table(t) => find_entry(text, t, key, out),
                _ => false,
            }),
            _ => false,
        };
        if found {
            return true;
        }
    }
    false
}

/// The ranges of one entry (key span `key`, value `value`) and of everything under it.
fn entry(
    text: &str,
    key: Range<usize>,
    value: &toml::Spanned<toml::de::DeValue<'_>>,
    out: &mut Vec<Range<usize>>,
) {
    let span = value.span();
    let opens =
        |s: &Range<usize>, with: &str| text.get(s.clone()).is_some_and(|t| t.starts_with(with));
    match value.get_ref() {
        // A table from a `[header]` (or a dotted key): its header, then each entry under it.
        toml::de::DeValue::Table(t) if !opens(&span, "{") => {
            if opens(&span, "[") {
                out.push(span);
            }
            for (k, v) in t.iter() {
                entry(text, k.span(), v, out);
            }
        }
        // An array of `[[header]]` tables: each table's header and entries.
        toml::de::DeValue::Array(items)
            if items.first().is_some_and(|item| opens(&item.span(), "[[")) =>
        {
            for item in items {
                out.push(item.span());
                if let toml::de::DeValue::Table(t) = item.get_ref() {
                    for (k, v) in t.iter() {
                        entry(text, k.span(), v, out);
                    }
                }
            }
        }
        _ => out.push(key_value(text, key.start, span.end)),
    }
}

/// `key = value` from the key at `start` to the value's `end`, widened to a dotted key's first
/// part, and to the comma that separates it from a neighbour in an inline table.
fn key_value(text: &str, start: usize, end: usize) -> Range<usize> {
    let bytes = text.as_bytes();
    let mut from = start;
    while from > 0 && !matches!(bytes[from - 1], b'\n' | b'{' | b',' | b'[') {
        from -= 1;
    }
    let after = if from > 0 { bytes[from - 1] } else { b'\n' };
    if after == b',' {
        return from - 1..end;
    }
    while from < start && bytes[from].is_ascii_whitespace() {
        from += 1;
    }
    let mut to = end;
    while to < bytes.len() && matches!(bytes[to], b' ' | b'\t') {
        to += 1;
    }
    if after == b'{' && to < bytes.len() && bytes[to] == b',' {
        return from..to + 1;
    }
    from..end
}

/// The entry a value belongs to: the innermost `key = value` whose value holds a span, and the
/// element of an array of tables (`[[agents]]`, `actions = [{ … }]`) that holds the entry, if any.
#[derive(Debug, Clone, PartialEq)]
pub struct Owner {
    /// Span of the entry's key.
    pub key: Range<usize>,
    /// The key as written.
    pub name: String,
    /// From the first to the last byte of the table that holds the entry.
    pub table: Range<usize>,
    /// The array element that holds the entry: what to blank to drop it, its extent, its `name`.
    pub item: Option<Item>,
}

/// An element of an array of tables.
#[derive(Debug, Clone, PartialEq)]
pub struct Item {
    /// Blanking these leaves the array without the element.
    pub ranges: Vec<Range<usize>>,
    /// From its first to its last byte.
    pub extent: Range<usize>,
    /// Its `name = "…"`, if it has one.
    pub name: Option<String>,
    /// The key of the array it is an element of (`agents`, `obstacles`, `actions`).
    pub array: String,
}

/// The entry that holds `span` (a value, or a part of one), anywhere in the document.
pub fn owner(text: &str, span: &Range<usize>) -> Option<Owner> {
    let doc = toml::de::DeTable::parse(text).ok()?;
    let root = extent_of_table(doc.get_ref(), 0..0);
    owner_in(text, doc.get_ref(), root, None, span)
}

fn owner_in(
    text: &str,
    table: &toml::de::DeTable<'_>,
    table_extent: Range<usize>,
    item: Option<&Item>,
    span: &Range<usize>,
) -> Option<Owner> {
    use toml::de::DeValue;
    let holds = |r: &Range<usize>| r.start <= span.start && span.end <= r.end;
    for (k, v) in table.iter() {
        let extent = extent_of(v);
        if !holds(&extent) {
            continue;
        }
        let deeper = match v.get_ref() {
            DeValue::Table(t) => owner_in(text, t, extent.clone(), item, span),
            DeValue::Array(items) => items.iter().find_map(|element| match element.get_ref() {
                DeValue::Table(t) if holds(&extent_of(element)) => {
                    let element = Item {
                        ranges: element_ranges(text, element),
                        extent: extent_of(element),
                        array: k.get_ref().to_string(),
                        name: t
                            .iter()
                            .find(|(k, _)| k.get_ref() == "name")
                            .and_then(|(_, v)| match v.get_ref() {
                                DeValue::String(s) => Some(s.to_string()),
                                _ => None,
                            }),
                    };
                    owner_in(text, t, element.extent.clone(), Some(&element), span)
                }
                _ => None,
            }),
            _ => None,
        };
        return deeper.or_else(|| {
            Some(Owner {
                key: k.span(),
                name: k.get_ref().to_string(),
                table: table_extent.clone(),
                item: item.cloned(),
            })
        });
    }
    None
}

/// From the first to the last byte of a value and everything under it (a `[header]` table's own
/// span is its header alone).
fn extent_of(value: &toml::Spanned<toml::de::DeValue<'_>>) -> Range<usize> {
    match value.get_ref() {
        toml::de::DeValue::Table(t) => extent_of_table(t, value.span()),
        toml::de::DeValue::Array(items) => items
            .iter()
            .map(extent_of)
            .fold(value.span(), |a, b| hull(&a, &b)),
        _ => value.span(),
    }
}

/// A table's own span is empty where it has no text of its own (the document, a dotted key's
/// table): then its extent is its entries'.
fn extent_of_table(table: &toml::de::DeTable<'_>, own: Range<usize>) -> Range<usize> {
    let entries = table
        .iter()
        .map(|(k, v)| hull(&k.span(), &extent_of(v)))
        .reduce(|a, b| hull(&a, &b));
    match entries {
        Some(e) if !own.is_empty() => hull(&own, &e),
        Some(e) => e,
        None => own,
    }
}

fn hull(a: &Range<usize>, b: &Range<usize>) -> Range<usize> {
    a.start.min(b.start)..a.end.max(b.end)
}

/// The ranges that hold one element of an array: a `[[header]]` table's header and entries, or an
/// inline table with the comma that separates it from a neighbour.
fn element_ranges(text: &str, element: &toml::Spanned<toml::de::DeValue<'_>>) -> Vec<Range<usize>> {
    let span = element.span();
    if text.get(span.clone()).is_some_and(|t| t.starts_with("[[")) {
        let mut out = vec![span];
        if let toml::de::DeValue::Table(t) = element.get_ref() {
            for (k, v) in t.iter() {
                entry(text, k.span(), v, &mut out);
            }
        }
        return out;
    }
    let bytes = text.as_bytes();
    let mut to = span.end;
    while to < bytes.len() && bytes[to].is_ascii_whitespace() {
        to += 1;
    }
    let mut from = span.start;
    while from > 0 && bytes[from - 1].is_ascii_whitespace() {
        from -= 1;
    }
    let inline = if to < bytes.len() && bytes[to] == b',' {
        span.start..to + 1
    } else if from > 0 && bytes[from - 1] == b',' {
        from - 1..span.end
    } else {
        span
    };
    vec![inline]
}

/// `text` with every byte of `ranges` but line breaks turned into spaces: the same length and
/// lines, so every other span still points where it did.
pub fn blanked(text: &str, ranges: &[Range<usize>]) -> String {
    let mut bytes = text.as_bytes().to_vec();
    for r in ranges {
        for b in bytes.get_mut(r.clone()).into_iter().flatten() {
            if !matches!(*b, b'\n' | b'\r') {
                *b = b' ';
            }
        }
    }
    // Spans fall on character boundaries, so whole characters became spaces.
    String::from_utf8(bytes).unwrap_or_else(|_| text.to_string())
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

    /// Blanks the entry at the first occurrence of `key` (a key name in `text`).
    fn without(text: &str, key: &str) -> String {
        let start = text.find(key).expect("in the text");
        let ranges = entry_ranges(text, &(start..start + key.len())).expect("an entry");
        let out = blanked(text, &ranges);
        assert_eq!(out.len(), text.len());
        assert_eq!(out.lines().count(), text.lines().count());
        out
    }

    fn squeeze(text: &str) -> String {
        text.split_whitespace().collect::<Vec<_>>().join(" ")
    }

    #[test]
    fn an_entry_is_blanked_with_all_it_holds_and_nothing_else() {
        let text = "x = 1\nzz = [1,\n 2]\n[sub]\ny = 2\n";
        assert_eq!(squeeze(&without(text, "zz")), "x = 1 [sub] y = 2");
        let text = "x = 1\n[subb]\ny = 2\n[subb.deep]\nq = 3\n[sub]\ny = 1\n";
        assert_eq!(squeeze(&without(text, "subb")), "x = 1 [sub] y = 1");
        let text = "x = 1\nsub.q = 2\n";
        assert_eq!(squeeze(&without(text, "q")), "x = 1");
        let text = "[[agents]]\ny = 2\n[[agents]]\ny = 3\nq = 4\n";
        assert_eq!(
            squeeze(&without(text, "q")),
            "[[agents]] y = 2 [[agents]] y = 3"
        );
        let text = "x = 1\n[[agentz]]\ny = 2\n[[agentz]]\ny = 3\n";
        assert_eq!(squeeze(&without(text, "agentz")), "x = 1");
        let text = "sub = { y = 1, r = 2 }\n";
        assert_eq!(squeeze(&without(text, "r")), "sub = { y = 1 }");
        let text = "sub = { r = 2, y = 1 }\n";
        assert_eq!(squeeze(&without(text, "r")), "sub = { y = 1 }");
        let text = "sub = { r = 2 }\n";
        assert_eq!(squeeze(&without(text, "r")), "sub = { }");
        for blank in [
            without("x = 1\nsub.q = 2\n", "q"),
            without("sub = { y = 1, r = 2 }\n", "r"),
            without("sub = { r = 2, y = 1 }\n", "r"),
        ] {
            assert!(toml::de::DeTable::parse(&blank).is_ok(), "{blank:?}");
        }
    }

    #[test]
    fn a_value_is_owned_by_its_innermost_entry_and_array_element() {
        let text = "x = 1\n[[agents]]\nname = \"a\"\nstart = [1, \"q\", 3]\n\
                    actions = [{ name = \"p\", duration = \"z\" }, { name = \"r\" }]\n[[agents]]\nname = \"b\"\n";
        let at = |needle: &str| {
            let start = text.find(needle).expect("in the text");
            start..start + needle.len()
        };
        let owner = owner(text, &at("\"q\"")).expect("owned");
        assert_eq!(owner.name, "start");
        let item = owner.item.expect("in an agent");
        assert_eq!(item.name.as_deref(), Some("a"));
        assert_eq!(
            squeeze(&blanked(text, &item.ranges)),
            "x = 1 [[agents]] name = \"b\""
        );
        let owner = super::owner(text, &at("\"z\"")).expect("owned");
        assert_eq!(owner.name, "duration");
        let item = owner.item.expect("in an action");
        assert_eq!(item.name.as_deref(), Some("p"));
        assert_eq!(item.array, "actions");
        let without = blanked(text, &item.ranges);
        assert!(toml::de::DeTable::parse(&without).is_ok(), "{without:?}");
        assert!(
            squeeze(&without).contains("actions = [ { name = \"r\" }]"),
            "{without}"
        );
        let owner = super::owner(text, &(4..5)).expect("owned");
        assert_eq!((owner.name.as_str(), owner.item), ("x", None));
    }

    #[test]
    fn key_paths_find_nested_values() {
        let text = "[planner]\nseed = 3\n[planner.bitrrt]\nrange = -1.0\n";
        let span = value_span(text, &["planner", "bitrrt", "range"]).expect("found");
        assert_eq!(&text[span], "-1.0");
        assert!(value_span(text, &["planner", "nothing"]).is_none());
    }
}
