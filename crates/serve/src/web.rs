//! The page, embedded in the binary: plain JavaScript modules, no build step.

/// `(file, contents, MIME type)` of every asset.
const ASSETS: &[(&str, &str, &str)] = &[
    (
        "index.html",
        include_str!("../web/index.html"),
        "text/html; charset=utf-8",
    ),
    (
        "style.css",
        include_str!("../web/style.css"),
        "text/css; charset=utf-8",
    ),
    (
        "app.js",
        include_str!("../web/app.js"),
        "text/javascript; charset=utf-8",
    ),
    (
        "gl.js",
        include_str!("../web/gl.js"),
        "text/javascript; charset=utf-8",
    ),
    (
        "math.js",
        include_str!("../web/math.js"),
        "text/javascript; charset=utf-8",
    ),
    (
        "xr.js",
        include_str!("../web/xr.js"),
        "text/javascript; charset=utf-8",
    ),
];

/// An asset's contents and MIME type.
pub fn asset(file: &str) -> Option<(&'static str, &'static str)> {
    ASSETS
        .iter()
        .find(|(name, _, _)| *name == file)
        .map(|(_, body, mime)| (*body, *mime))
}
