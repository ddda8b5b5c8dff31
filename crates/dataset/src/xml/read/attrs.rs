//! Attributes of the strict path, decoded once per element.

use quick_xml::events::BytesStart;

use super::decimal::parse_f32;
use super::vertex::{is_name_byte, skip_ws};

type Attr<'a> = std::borrow::Cow<'a, str>;

/// An element's attributes, decoded once. Each key carries a fingerprint (its length
/// and first seven bytes) so lookups and the duplicate check compare one word per key
/// instead of calling `memcmp` (this was a hot spot of the per-frame elements).
pub(super) struct Attrs<'a>(Vec<(u64, &'a str, Attr<'a>)>);

/// Equal fingerprints mean equal keys for keys of up to seven bytes; longer keys are
/// confirmed by comparing the bytes.
#[inline]
fn key_fingerprint(k: &str) -> u64 {
    let b = k.as_bytes();
    let mut w = [0u8; 8];
    let n = b.len().min(7);
    w[..n].copy_from_slice(&b[..n]);
    w[7] = u8::try_from(b.len()).unwrap_or(u8::MAX);
    u64::from_le_bytes(w)
}

/// Splits `raw` (an element's text after its name) into `name="value"` pairs when
/// it has the plain shape the writer emits: whitespace-separated pairs, either quote,
/// no entities, no duplicates. `None` leaves the element to quick-xml's attribute
/// parser, which accepts the same pairs and reports what is wrong with the rest.
fn plain_attrs<'a>(raw: &'a str, out: &mut Vec<(u64, &'a str, Attr<'a>)>) -> Option<()> {
    let b = raw.as_bytes();
    let mut i = 0;
    loop {
        let j = skip_ws(b, i);
        if j == b.len() {
            return first_duplicate(out.iter().map(|(f, k, _)| (*f, *k)))
                .is_none()
                .then_some(());
        }
        if j == i {
            return None;
        }
        let mut k = j;
        while k < b.len() && is_name_byte(b[k]) {
            k += 1;
        }
        if k == j || b.get(k) != Some(&b'=') {
            return None;
        }
        let quote = *b.get(k + 1)?;
        if quote != b'"' && quote != b'\'' {
            return None;
        }
        let start = k + 2;
        let len = b.get(start..)?.iter().position(|&c| c == quote)?;
        let value = &raw[start..start + len];
        if value.bytes().any(|c| c == b'&' || c == b'<') {
            return None;
        }
        let key = &raw[j..k];
        out.push((key_fingerprint(key), key, Attr::Borrowed(value)));
        i = start + len + 1;
    }
}

impl<'a> Attrs<'a> {
    pub(super) fn of(e: &'a BytesStart<'_>) -> std::result::Result<Self, String> {
        let mut v: Vec<(u64, &'a str, Attr<'a>)> = Vec::with_capacity(16);
        if plain_attrs(e.attributes_raw(), &mut v).is_some() {
            return Ok(Attrs(v));
        }
        v.clear();
        // Duplicates are checked once at the end, in linear time, instead of by
        // quick-xml (whose check is quadratic in the attribute count).
        for a in e.attributes().with_checks(false) {
            let a = a.map_err(|err| format!("xml syntax: bad attribute: {err}"))?;
            let key = a.key.0;
            // Character and entity references (`&#48;.25`) are resolved like XML does.
            let value = if a.value.contains('&') {
                let v = a
                    .normalized_value(quick_xml::XmlVersion::Explicit1_0)
                    .map_err(|err| format!("attribute {key}: {err}"))?;
                Attr::Owned(v.into_owned())
            } else {
                a.value
            };
            v.push((key_fingerprint(key), key, value));
        }
        if let Some(key) = first_duplicate(v.iter().map(|(f, k, _)| (*f, *k))) {
            return Err(format!("xml syntax: duplicate attribute `{key}`"));
        }
        Ok(Attrs(v))
    }

    pub(super) fn get(&self, key: &str) -> Option<&str> {
        let fp = key_fingerprint(key);
        self.0
            .iter()
            .find(|(f, k, _)| *f == fp && (key.len() < 8 || *k == key))
            .map(|(_, _, v)| v.as_ref())
    }

    pub(super) fn f32(&self, key: &str) -> std::result::Result<Option<f32>, String> {
        self.get(key)
            .map(|v| parse_f32(v).map_err(|m| format!("{key}: {m}")))
            .transpose()
    }

    pub(super) fn u32(&self, key: &str) -> std::result::Result<Option<u32>, String> {
        self.get(key)
            .map(|v| {
                v.trim()
                    .parse()
                    .map_err(|_| format!("{key}={} is not a non-negative integer", shown(v)))
            })
            .transpose()
    }

    /// `Ok(None)` if any of the three is missing.
    pub(super) fn xyz(&self, keys: [&str; 3]) -> std::result::Result<Option<[f32; 3]>, String> {
        let mut out = [0f32; 3];
        for (slot, k) in out.iter_mut().zip(keys) {
            match self.f32(k)? {
                Some(v) => *slot = v,
                None => return Ok(None),
            }
        }
        Ok(Some(out))
    }

    pub(super) fn quat(&self) -> std::result::Result<[f32; 4], String> {
        let mut q = [0f32; 4];
        for (slot, k) in q.iter_mut().zip(["qx", "qy", "qz", "qw"]) {
            *slot = self.f32(k)?.ok_or("orientation needs qx, qy, qz and qw")?;
        }
        check_rotation(q)?;
        Ok(q)
    }

    pub(super) fn bool(&self, key: &str) -> std::result::Result<bool, String> {
        match self.get(key) {
            Some("1") | Some("true") => Ok(true),
            Some("0") | Some("false") => Ok(false),
            Some(v) => Err(format!("{key}={} is not 0 or 1", shown(v))),
            None => Err(format!("missing {key} attribute")),
        }
    }
}

/// Rejects an orientation that is no rotation: the zero quaternion (any other one
/// normalises to a rotation).
pub(super) fn check_rotation(q: [f32; 4]) -> std::result::Result<(), String> {
    if q.iter().all(|&v| v == 0.0) {
        return Err("orientation (0, 0, 0, 0) is a zero quaternion, not a rotation".into());
    }
    Ok(())
}

/// The first key that occurs twice, in linear expected time: pairwise for the handful
/// of attributes real elements have, a hash set beyond that (an element with 200k
/// attributes took 22 s with the pairwise check).
pub(crate) fn first_duplicate<'k>(
    keys: impl ExactSizeIterator<Item = (u64, &'k str)> + Clone,
) -> Option<&'k str> {
    if keys.len() <= 16 {
        let all: Vec<(u64, &str)> = keys.collect();
        return all
            .iter()
            .enumerate()
            .find_map(|(i, (f, k))| all[..i].iter().any(|(g, l)| g == f && l == k).then_some(*k));
    }
    let mut seen = std::collections::HashSet::with_capacity(keys.len());
    keys.map(|(_, k)| k).find(|k| !seen.insert(*k))
}

/// Longest attribute value quoted whole in an error message, bytes.
const SHOWN_MAX: usize = 40;

/// `"value"` for an error message, cut after [`SHOWN_MAX`] bytes (a 20 MB attribute
/// was echoed whole) with its length said.
pub(crate) fn shown(v: &str) -> String {
    if v.len() <= SHOWN_MAX {
        return format!("\"{v}\"");
    }
    let mut end = SHOWN_MAX;
    while !v.is_char_boundary(end) {
        end -= 1;
    }
    format!("\"{}...\" ({} bytes)", &v[..end], v.len())
}

pub(super) fn attr_u32(e: &BytesStart<'_>, key: &str) -> std::result::Result<Option<u32>, String> {
    Attrs::of(e)?.u32(key)
}

#[cfg(test)]
mod tests {
    /// The plain attribute splitter answers exactly like quick-xml where it answers.
    #[test]
    fn plain_attribute_splitter_agrees_with_quick_xml() {
        use quick_xml::events::BytesStart;
        let cases = [
            (r#"a x="1" y='2'  z="-0.5""#, true),
            (r#"a side="left" held="none""#, true),
            ("a\n  x=\"1\"\t", true),
            (r#"a"#, true),
            (r#"a v="x &amp; y""#, false),
            (r#"a x = "1""#, false),
            (r#"a x="1"y="2""#, false),
            (r#"a x="1" x="2""#, false),
            (r#"a x=1"#, false),
        ];
        for (text, plain) in cases {
            let e = BytesStart::from_content(text, 1);
            let mut fast = Vec::new();
            let got = super::plain_attrs(e.attributes_raw(), &mut fast);
            assert_eq!(got.is_some(), plain, "{text}");
            if plain {
                let want: Vec<(String, String)> = e
                    .attributes()
                    .map(|a| {
                        let a = a.expect("valid");
                        (a.key.0.to_owned(), a.value.into_owned())
                    })
                    .collect();
                let fast: Vec<(String, String)> = fast
                    .into_iter()
                    .map(|(_, k, v)| (k.to_owned(), v.into_owned()))
                    .collect();
                assert_eq!(fast, want, "{text}");
            }
        }
    }
}
