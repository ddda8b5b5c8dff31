//! A tiny element tree for the small parts of a file (header, positional frames).

use quick_xml::events::BytesStart;

/// One element: name, attributes, concatenated text, child elements, start position.
#[derive(Debug, Clone, Default)]
pub(crate) struct Node {
    pub name: String,
    pub attrs: Vec<(String, String)>,
    pub text: String,
    pub children: Vec<Node>,
    pub line: u32,
    pub col: u32,
}

impl Node {
    pub(crate) fn from_start(e: &BytesStart<'_>, (line, col): (u32, u32)) -> Result<Self, String> {
        let name = e.name().as_ref().to_owned();
        let mut attrs = Vec::new();
        // Duplicates are checked once at the end in linear time (quick-xml's own check
        // is quadratic in the attribute count).
        for a in e.attributes().with_checks(false) {
            let a = a.map_err(|err| format!("xml syntax: bad attribute in <{name}>: {err}"))?;
            let key = a.key.as_ref().to_owned();
            let value = a
                .normalized_value(quick_xml::XmlVersion::Explicit1_0)
                .map_err(|err| format!("attribute {key} of <{name}>: {err}"))?
                .into_owned();
            attrs.push((key, value));
        }
        let keys = attrs
            .iter()
            .map(|(k, _): &(String, String)| (0, k.as_str()));
        if let Some(key) = crate::xml::read::first_duplicate(keys) {
            return Err(format!(
                "xml syntax: duplicate attribute `{key}` in <{name}>"
            ));
        }
        Ok(Node {
            name,
            attrs,
            line,
            col,
            ..Node::default()
        })
    }

    pub(crate) fn attr(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// The first attribute whose name matches any of `keys`, case-insensitively.
    pub(crate) fn attr_any(&self, keys: &[&str]) -> Option<(&str, &str)> {
        keys.iter().find_map(|want| {
            self.attrs
                .iter()
                .find(|(k, _)| k.eq_ignore_ascii_case(want))
                .map(|(k, v)| (k.as_str(), v.as_str()))
        })
    }

    pub(crate) fn child(&self, name: &str) -> Option<&Node> {
        self.children.iter().find(|c| c.name == name)
    }

    /// The first child whose lowercase name contains any of `needles`.
    pub(crate) fn child_like(&self, needles: &[&str]) -> Option<&Node> {
        self.children.iter().find(|c| {
            let n = c.name.to_ascii_lowercase();
            needles.iter().any(|w| n.contains(w))
        })
    }
}

/// Appends `s` with `&`, `<`, `>` and, in attribute values, `"` escaped.
fn escape_into(out: &mut String, s: &str, attr: bool) {
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' if attr => out.push_str("&quot;"),
            '\n' if attr => out.push_str("&#10;"),
            '\t' if attr => out.push_str("&#9;"),
            '\r' => out.push_str("&#13;"),
            c => out.push(c),
        }
    }
}

impl Node {
    /// The element as canonical XML: attributes in their order, the text trimmed (text
    /// that is only whitespace is dropped) before the children, no whitespace between
    /// elements. Reading the result back gives a node with the same serialisation.
    pub(crate) fn to_xml(&self) -> String {
        let mut out = String::new();
        self.write_xml(&mut out);
        out
    }

    fn write_xml(&self, out: &mut String) {
        out.push('<');
        out.push_str(&self.name);
        for (k, v) in &self.attrs {
            out.push(' ');
            out.push_str(k);
            out.push_str("=\"");
            escape_into(out, v, true);
            out.push('"');
        }
        let text = self.text.trim();
        if text.is_empty() && self.children.is_empty() {
            out.push_str("/>");
            return;
        }
        out.push('>');
        escape_into(out, text, false);
        for c in &self.children {
            c.write_xml(out);
        }
        out.push_str("</");
        out.push_str(&self.name);
        out.push('>');
    }
}

/// Checks that `xml` is exactly one well-formed element (what [`crate::Opaque`] holds),
/// with no DTD, processing instruction or entity other than the five predefined ones and
/// character references, nested at most `max_depth` deep.
pub(crate) fn check_fragment(xml: &str, max_depth: usize) -> Result<(), String> {
    use quick_xml::events::Event;
    let mut r = quick_xml::Reader::from_str(xml);
    r.config_mut().check_end_names = true;
    let (mut depth, mut roots) = (0usize, 0usize);
    loop {
        let ev = r
            .read_event()
            .map_err(|e| format!("not well-formed XML: {e}"))?;
        match ev {
            Event::Start(e) => {
                if depth == 0 {
                    roots += 1;
                }
                Node::from_start(&e, (0, 0))?;
                depth += 1;
                if depth > max_depth {
                    return Err(format!("nested deeper than {max_depth}"));
                }
            }
            Event::Empty(e) => {
                if depth == 0 {
                    roots += 1;
                }
                Node::from_start(&e, (0, 0))?;
            }
            Event::End(_) => depth = depth.saturating_sub(1),
            Event::Text(t) if depth == 0 && !t.trim().is_empty() => {
                return Err("text outside the element".into());
            }
            Event::GeneralRef(g) => {
                let known = matches!(&*g, "lt" | "gt" | "amp" | "quot" | "apos")
                    || g.resolve_char_ref().ok().flatten().is_some();
                if !known {
                    return Err("an entity reference other than the predefined ones".into());
                }
            }
            Event::DocType(_) | Event::PI(_) | Event::Decl(_) => {
                return Err("a DTD, declaration or processing instruction".into());
            }
            Event::Eof => break,
            _ => {}
        }
    }
    match roots {
        1 if depth == 0 => Ok(()),
        1 => Err("an element is not closed".into()),
        0 => Err("no element".into()),
        n => Err(format!("{n} elements where one is expected")),
    }
}
