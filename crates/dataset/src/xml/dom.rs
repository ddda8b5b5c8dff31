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
