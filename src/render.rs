//! A small software renderer for recordings: flat-shaded cloth from an oblique camera and
//! from the top, the table plane, controllers with their trigger values, the 8 grasp
//! points (grasped ones highlighted) and the frame time, into PNG frames, an animated
//! GIF, or one PNG contact sheet of frames spread evenly over the recording.
//!
//! The cameras are fixed for the whole recording (fitted to every frame's cloth and
//! tracked controllers in a first pass), so the animation does not jump. Output is
//! deterministic: the same recording and options give the same bytes, whatever the
//! thread count.
//!
//! ```no_run
//! use clothtool::render::{RenderOptions, render_recording};
//! let summary = render_recording(
//!     "fold.xml".as_ref(),
//!     "fold.gif".as_ref(),
//!     &RenderOptions::default(),
//!     &mut |_, _| {},
//! )?;
//! println!("{} frames", summary.frames);
//! # Ok::<(), clothtool::render::RenderError>(())
//! ```

use std::io::Write;
use std::path::{Path, PathBuf};

use dataset::{AtomicFile, DatasetError, Frame, Header, Holder, ReadOptions};
use rayon::prelude::*;
use tiny_skia::{
    Color, FillRule, Paint, PathBuilder, Pixmap, PixmapPaint, Rect, Stroke, Transform,
};

/// Errors of the renderer.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    /// Reading the recording failed.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// Writing an output failed.
    #[error("{file}: {source}")]
    Io {
        /// Output file or directory.
        file: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// Encoding a PNG or GIF failed.
    #[error("{file}: {msg}")]
    Encode {
        /// Output file.
        file: PathBuf,
        /// What failed.
        msg: String,
    },
    /// Bad options (size, every).
    #[error("{0}")]
    Options(String),
    /// The recording has no frames.
    #[error("{0}: the recording has no frames")]
    Empty(PathBuf),
}

/// Which panels to draw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum View {
    /// Oblique and top views side by side (each half the width).
    #[default]
    Both,
    /// The oblique perspective view only.
    Oblique,
    /// The top (orthographic) view only.
    Top,
}

/// Rendering options.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// Image width, px (whole image, all panels).
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Render every N-th frame (1 = all).
    pub every: u32,
    /// Panels.
    pub view: View,
    /// Contact sheets (`out` ends in `.png`): frames on the sheet, spread evenly from the
    /// first to the last of the recording (with [`RenderOptions::every`] applied first).
    pub sheet_frames: u32,
    /// Contact sheets: tiles per row.
    pub sheet_columns: u32,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            width: 640,
            height: 360,
            every: 1,
            view: View::Both,
            sheet_frames: 8,
            sheet_columns: 4,
        }
    }
}

/// What [`render_recording`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderSummary {
    /// Frames rendered.
    pub frames: u64,
    /// Frames in the recording.
    pub recording_frames: u64,
    /// Image size, px.
    pub size: [u32; 2],
    /// GIF file, contact sheet or PNG directory.
    pub output: PathBuf,
    /// True for an animated GIF.
    pub gif: bool,
    /// True for a contact sheet (one PNG).
    pub sheet: bool,
    /// Bytes written.
    pub bytes: u64,
}

/// Axis-aligned bounds of everything drawn, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Minimum corner.
    pub min: [f32; 3],
    /// Maximum corner.
    pub max: [f32; 3],
}

impl Bounds {
    fn empty() -> Self {
        Self {
            min: [f32::INFINITY; 3],
            max: [f32::NEG_INFINITY; 3],
        }
    }

    fn add(&mut self, p: [f32; 3]) {
        if p.iter().all(|x| x.is_finite()) {
            for (k, &v) in p.iter().enumerate() {
                self.min[k] = self.min[k].min(v);
                self.max[k] = self.max[k].max(v);
            }
        }
    }

    /// Bounds of the cloth and the tracked controllers of a frame.
    pub fn add_frame(&mut self, f: &Frame) {
        f.positions.iter().for_each(|&p| self.add(p));
        f.controllers
            .iter()
            .filter(|c| c.tracked)
            .for_each(|c| self.add(c.position));
    }

    /// Grown to include the table plane (z = 0) under the cloth with a margin.
    fn with_table(mut self) -> Self {
        if !self.min[0].is_finite() {
            return Self {
                min: [-0.5, -0.5, 0.0],
                max: [0.5, 0.5, 0.5],
            };
        }
        let m = 0.12
            * (self.max[0] - self.min[0])
                .max(self.max[1] - self.min[1])
                .max(0.1);
        for k in 0..2 {
            self.min[k] -= m;
            self.max[k] += m;
        }
        self.min[2] = self.min[2].min(0.0);
        self.max[2] = self.max[2].max(self.min[2] + 0.05);
        self
    }

    fn corners(&self) -> [[f32; 3]; 8] {
        std::array::from_fn(|i| {
            [
                if i & 1 == 0 { self.min[0] } else { self.max[0] },
                if i & 2 == 0 { self.min[1] } else { self.max[1] },
                if i & 4 == 0 { self.min[2] } else { self.max[2] },
            ]
        })
    }
}

/// A fixed camera: a projection to panel pixels plus depth (larger = farther).
#[derive(Debug, Clone, Copy)]
struct Camera {
    kind: View,
    eye: [f32; 3],
    right: [f32; 3],
    up: [f32; 3],
    forward: [f32; 3],
    scale: f32,
    offset: [f32; 2],
    panel_x: f32,
}

type V3 = [f32; 3];

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: V3, b: V3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn normalize(a: V3) -> V3 {
    let n = dot(a, a).sqrt();
    if n > 1e-12 {
        a.map(|x| x / n)
    } else {
        [0.0, 0.0, 1.0]
    }
}

impl Camera {
    /// Fits the camera so that `b` fills the panel `[x0, x0 + w) x [0, h)` with a margin.
    fn fit(kind: View, b: &Bounds, x0: f32, w: f32, h: f32) -> Self {
        let center = [
            0.5 * (b.min[0] + b.max[0]),
            0.5 * (b.min[1] + b.max[1]),
            0.5 * (b.min[2] + b.max[2]),
        ];
        let radius = 0.5 * dot(sub(b.max, b.min), sub(b.max, b.min)).sqrt().max(0.05);
        let mut cam = match kind {
            View::Top | View::Both => Camera {
                kind: View::Top,
                eye: [center[0], center[1], b.max[2] + 1.0],
                right: [1.0, 0.0, 0.0],
                up: [0.0, 1.0, 0.0],
                forward: [0.0, 0.0, -1.0],
                scale: 1.0,
                offset: [0.0; 2],
                panel_x: x0,
            },
            View::Oblique => {
                // From the front-left (the demonstrator's side, -y), 35° above the table.
                let (az, el) = ((-62f32).to_radians(), 35f32.to_radians());
                let dir = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
                let eye = [
                    center[0] + 3.0 * radius * dir[0],
                    center[1] + 3.0 * radius * dir[1],
                    center[2] + 3.0 * radius * dir[2],
                ];
                let forward = normalize(sub(center, eye));
                let right = normalize(cross(forward, [0.0, 0.0, 1.0]));
                let up = cross(right, forward);
                Camera {
                    kind: View::Oblique,
                    eye,
                    right,
                    up,
                    forward,
                    scale: 1.0,
                    offset: [0.0; 2],
                    panel_x: x0,
                }
            }
        };
        let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for c in b.corners() {
            let (p, _) = cam.raw(c);
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let margin = 0.06;
        let (aw, ah) = (w * (1.0 - 2.0 * margin), h * (1.0 - 2.0 * margin));
        let s = (aw / (hi[0] - lo[0]).max(1e-6)).min(ah / (hi[1] - lo[1]).max(1e-6));
        cam.scale = s;
        cam.offset = [
            x0 + 0.5 * w - s * 0.5 * (lo[0] + hi[0]),
            0.5 * h - s * 0.5 * (lo[1] + hi[1]),
        ];
        cam
    }

    /// Projection before the panel fit: (x, y down) and depth.
    fn raw(&self, p: V3) -> ([f32; 2], f32) {
        let d = sub(p, self.eye);
        let (x, y, z) = (dot(d, self.right), dot(d, self.up), dot(d, self.forward));
        match self.kind {
            View::Oblique => {
                let z = z.max(1e-4);
                ([x / z, -y / z], z)
            }
            _ => ([x, -y], z),
        }
    }

    fn project(&self, p: V3) -> ([f32; 2], f32) {
        let (q, depth) = self.raw(p);
        (
            [
                self.offset[0] + self.scale * q[0],
                self.offset[1] + self.scale * q[1],
            ],
            depth,
        )
    }

    /// Unit vector from `p` toward the camera.
    fn toward(&self, p: V3) -> V3 {
        match self.kind {
            View::Oblique => normalize(sub(self.eye, p)),
            _ => [0.0, 0.0, 1.0],
        }
    }
}

/// Everything fixed over a recording: cameras, image size, topology.
#[derive(Debug, Clone)]
pub struct Renderer {
    width: u32,
    height: u32,
    cameras: Vec<Camera>,
    triangles: Vec<[u32; 3]>,
    table: Bounds,
}

const LEFT_COLOR: [u8; 3] = [220, 50, 47];
const RIGHT_COLOR: [u8; 3] = [40, 170, 70];
const FRONT_COLOR: [f32; 3] = [95.0, 150.0, 225.0];
const BACK_COLOR: [f32; 3] = [225.0, 140.0, 60.0];

fn paint(rgb: [u8; 3], alpha: f32) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color(Color::from_rgba8(
        rgb[0],
        rgb[1],
        rgb[2],
        (alpha.clamp(0.0, 1.0) * 255.0).round() as u8,
    ));
    p.anti_alias = true;
    p
}

fn hand_color(h: Holder) -> [u8; 3] {
    match h {
        Holder::Right => RIGHT_COLOR,
        _ => LEFT_COLOR,
    }
}

/// Largest image side, px (the RGBA buffer of one frame stays under 64 MiB).
pub const MAX_SIDE: u32 = 4096;

/// Most grid lines drawn per axis; a wider table gets a coarser grid (10 cm, 1 m, 10 m, ...).
const MAX_GRID_LINES: f32 = 200.0;

/// Checks the image size and `every` before any work.
fn check_options(opts: &RenderOptions) -> Result<(), RenderError> {
    let (w, h) = (opts.width, opts.height);
    let min_w = if opts.view == View::Both { 32 } else { 16 };
    if !(min_w..=MAX_SIDE).contains(&w) || !(16..=MAX_SIDE).contains(&h) {
        return Err(RenderError::Options(format!(
            "image size {w}x{h} must be between {min_w}x16 and {MAX_SIDE}x{MAX_SIDE}"
        )));
    }
    if opts.every == 0 {
        return Err(RenderError::Options("--every must be at least 1".into()));
    }
    if opts.sheet_frames == 0 || opts.sheet_columns == 0 {
        return Err(RenderError::Options(
            "--sheet-frames and --sheet-columns must be at least 1".into(),
        ));
    }
    Ok(())
}

impl Renderer {
    /// A renderer for a recording with `header`, framing `bounds` (see
    /// [`Bounds::add_frame`]).
    ///
    /// # Errors
    /// [`RenderError::Options`] for a size below 16 x 16 or above 4096 x 4096.
    pub fn new(header: &Header, bounds: Bounds, opts: &RenderOptions) -> Result<Self, RenderError> {
        check_options(opts)?;
        let (w, h) = (opts.width, opts.height);
        let table = bounds.with_table();
        let (wf, hf) = (w as f32, h as f32);
        let cameras = match opts.view {
            View::Both => vec![
                Camera::fit(View::Oblique, &table, 0.0, 0.5 * wf, hf),
                Camera::fit(View::Top, &table, 0.5 * wf, 0.5 * wf, hf),
            ],
            v => vec![Camera::fit(v, &table, 0.0, wf, hf)],
        };
        Ok(Self {
            width: w,
            height: h,
            cameras,
            triangles: header.cloth.triangles.clone(),
            table,
        })
    }

    /// Renders one frame to an opaque RGBA image.
    pub fn render(&self, frame: &Frame) -> Pixmap {
        let mut pm = Pixmap::new(self.width, self.height).expect("size checked in new");
        pm.fill(Color::from_rgba8(246, 246, 243, 255));
        let panel_w = self.width / self.cameras.len() as u32;
        for (i, cam) in self.cameras.iter().enumerate() {
            let mut panel = Pixmap::new(panel_w, self.height).expect("size checked in new");
            panel.fill(Color::from_rgba8(246, 246, 243, 255));
            let local = Camera {
                offset: [cam.offset[0] - cam.panel_x, cam.offset[1]],
                ..*cam
            };
            self.draw_panel(&mut panel, &local, frame);
            pm.draw_pixmap(
                (i as u32 * panel_w) as i32,
                0,
                panel.as_ref(),
                &PixmapPaint::default(),
                Transform::identity(),
                None,
            );
            if i > 0 {
                let x = (i as u32 * panel_w) as f32;
                if let Some(r) = Rect::from_xywh(x - 0.5, 0.0, 1.0, self.height as f32) {
                    pm.fill_rect(r, &paint([180, 180, 180], 1.0), Transform::identity(), None);
                }
            }
        }
        let scale = (self.height / 120).clamp(1, 4) as f32;
        let text = format!("t={:.2}s", frame.time_s());
        draw_text(&mut pm, &text, 6.0, 6.0, scale, [30, 30, 30], true);
        pm
    }

    fn draw_panel(&self, pm: &mut Pixmap, cam: &Camera, frame: &Frame) {
        self.draw_table(pm, cam);
        let x = &frame.positions;
        let light = normalize([0.3, -0.5, 1.0]);
        // Painter's order: farthest triangle first (ties by index, so it is deterministic).
        let mut order: Vec<(f32, usize)> = Vec::with_capacity(self.triangles.len());
        for (i, t) in self.triangles.iter().enumerate() {
            if t.iter().all(|&p| (p as usize) < x.len()) {
                let c = centroid(t.map(|p| x[p as usize]));
                order.push((cam.project(c).1, i));
            }
        }
        order.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let stroke = Stroke {
            width: 0.6,
            ..Stroke::default()
        };
        for &(_, i) in &order {
            let [a, b, c] = self.triangles[i].map(|p| x[p as usize]);
            let n = normalize(cross(sub(b, a), sub(c, a)));
            let front = dot(n, cam.toward(centroid([a, b, c]))) >= 0.0;
            let nv = if front { n } else { n.map(|v| -v) };
            let base = if front { FRONT_COLOR } else { BACK_COLOR };
            let shade = 0.35 + 0.65 * dot(nv, light).max(0.0);
            let dark = if front { 1.0 } else { 0.8 };
            let rgb = base.map(|v| (v * shade * dark).clamp(0.0, 255.0) as u8);
            let mut pb = PathBuilder::new();
            let pa = cam.project(a).0;
            pb.move_to(pa[0], pa[1]);
            for q in [b, c] {
                let pq = cam.project(q).0;
                pb.line_to(pq[0], pq[1]);
            }
            pb.close();
            if let Some(path) = pb.finish() {
                let p = paint(rgb, 1.0);
                pm.fill_path(&path, &p, FillRule::Winding, Transform::identity(), None);
                // Same-colour hairline: hides anti-aliasing seams between triangles.
                pm.stroke_path(&path, &p, &stroke, Transform::identity(), None);
            }
        }
        if self.triangles.is_empty() {
            for &p in x {
                let q = cam.project(p).0;
                circle(pm, q, 1.5, [60, 110, 190], 1.0, None);
            }
        }
        let r = (self.height as f32 / 90.0).clamp(2.0, 8.0);
        for g in &frame.grasp_points {
            let q = cam.project(g.position).0;
            if g.holder == Holder::None {
                circle(pm, q, r * 0.7, [255, 255, 255], 1.0, Some([40, 40, 40]));
            } else {
                circle(
                    pm,
                    q,
                    r * 1.5,
                    [255, 220, 0],
                    1.0,
                    Some(hand_color(g.holder)),
                );
            }
        }
        let text_scale = (self.height as f32 / 240.0).clamp(1.0, 3.0).round();
        for (c, holder) in frame
            .controllers
            .iter()
            .zip([Holder::Left, Holder::Right])
            .filter(|(c, _)| c.tracked)
        {
            let q = cam.project(c.position).0;
            let foot = cam.project([c.position[0], c.position[1], 0.0]).0;
            line(pm, q, foot, [150, 150, 150], 1.0);
            let rgb = hand_color(holder);
            circle(pm, q, r * 1.8, rgb, 0.15 + 0.85 * c.trigger, Some(rgb));
            let label = format!(
                "{}{:.2}",
                if holder == Holder::Left { "L" } else { "R" },
                c.trigger
            );
            // Right of the marker, or left of it where the panel ends.
            let label_w = 6.0 * text_scale * label.len() as f32;
            let lx = if q[0] + r * 2.2 + label_w < pm.width() as f32 {
                q[0] + r * 2.2
            } else {
                q[0] - r * 2.2 - label_w
            };
            draw_text(
                pm,
                &label,
                lx,
                q[1] - 3.5 * text_scale,
                text_scale,
                rgb,
                false,
            );
        }
    }

    fn draw_table(&self, pm: &mut Pixmap, cam: &Camera) {
        let (lo, hi) = (self.table.min, self.table.max);
        let quad = [
            [lo[0], lo[1], 0.0],
            [hi[0], lo[1], 0.0],
            [hi[0], hi[1], 0.0],
            [lo[0], hi[1], 0.0],
        ];
        let mut pb = PathBuilder::new();
        for (i, &c) in quad.iter().enumerate() {
            let q = cam.project(c).0;
            if i == 0 {
                pb.move_to(q[0], q[1]);
            } else {
                pb.line_to(q[0], q[1]);
            }
        }
        pb.close();
        if let Some(path) = pb.finish() {
            pm.fill_path(
                &path,
                &paint([214, 206, 190], 1.0),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
        // A 10 cm grid for scale and perspective (coarser on a huge table), counted in
        // whole lines: `v += step` stops advancing once `step` is below v's precision.
        let grid = [196, 188, 172];
        let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let mut step = 0.1f32;
        while extent / step > MAX_GRID_LINES {
            step *= 10.0;
        }
        for k in grid_lines(lo[0], hi[0], step) {
            let v = k as f32 * step;
            line(
                pm,
                cam.project([v, lo[1], 0.0]).0,
                cam.project([v, hi[1], 0.0]).0,
                grid,
                1.0,
            );
        }
        for k in grid_lines(lo[1], hi[1], step) {
            let v = k as f32 * step;
            line(
                pm,
                cam.project([lo[0], v, 0.0]).0,
                cam.project([hi[0], v, 0.0]).0,
                grid,
                1.0,
            );
        }
    }
}

/// Indices `k` of the grid lines `k * step` within `lo..=hi` (empty for a non-finite range).
#[allow(clippy::reversed_empty_ranges)] // `1..=0` is the empty range on purpose.
fn grid_lines(lo: f32, hi: f32, step: f32) -> std::ops::RangeInclusive<i64> {
    let (a, b) = ((lo / step).ceil(), (hi / step).floor());
    if !(a.is_finite() && b.is_finite()) || b - a > 2.0 * MAX_GRID_LINES {
        return 1..=0;
    }
    a as i64..=b as i64
}

fn centroid(p: [V3; 3]) -> V3 {
    std::array::from_fn(|k| (p[0][k] + p[1][k] + p[2][k]) / 3.0)
}

fn circle(
    pm: &mut Pixmap,
    c: [f32; 2],
    r: f32,
    fill: [u8; 3],
    alpha: f32,
    outline: Option<[u8; 3]>,
) {
    if let Some(path) = PathBuilder::from_circle(c[0], c[1], r) {
        pm.fill_path(
            &path,
            &paint(fill, alpha),
            FillRule::Winding,
            Transform::identity(),
            None,
        );
        if let Some(o) = outline {
            let s = Stroke {
                width: (r / 4.0).max(1.0),
                ..Stroke::default()
            };
            pm.stroke_path(&path, &paint(o, 1.0), &s, Transform::identity(), None);
        }
    }
}

fn line(pm: &mut Pixmap, a: [f32; 2], b: [f32; 2], rgb: [u8; 3], width: f32) {
    let mut pb = PathBuilder::new();
    pb.move_to(a[0], a[1]);
    pb.line_to(b[0], b[1]);
    if let Some(path) = pb.finish() {
        let s = Stroke {
            width,
            ..Stroke::default()
        };
        pm.stroke_path(&path, &paint(rgb, 1.0), &s, Transform::identity(), None);
    }
}

/// A 5x7 bitmap glyph, one byte per row, bit 4 = leftmost column. Unknown characters
/// are blank.
fn glyph(c: char) -> [u8; 7] {
    match c {
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        '.' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C],
        '=' => [0x00, 0x00, 0x1F, 0x00, 0x1F, 0x00, 0x00],
        '-' => [0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00],
        ':' => [0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00],
        's' => [0x00, 0x00, 0x0E, 0x10, 0x0E, 0x01, 0x1E],
        't' => [0x08, 0x08, 0x1C, 0x08, 0x08, 0x09, 0x06],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
        'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
        _ => [0; 7],
    }
}

/// Draws `text` with the built-in 5x7 font, `scale` px per font pixel; `backdrop` puts a
/// translucent white box behind it.
fn draw_text(
    pm: &mut Pixmap,
    text: &str,
    x: f32,
    y: f32,
    scale: f32,
    rgb: [u8; 3],
    backdrop: bool,
) {
    let n = text.chars().count() as f32;
    if backdrop
        && let Some(r) = Rect::from_xywh(x - scale, y - scale, (6.0 * n + 1.0) * scale, 9.0 * scale)
    {
        pm.fill_rect(r, &paint([255, 255, 255], 0.8), Transform::identity(), None);
    }
    let mut p = paint(rgb, 1.0);
    p.anti_alias = false;
    for (i, c) in text.chars().enumerate() {
        let gx = x + 6.0 * scale * i as f32;
        for (row, bits) in glyph(c).iter().enumerate() {
            for col in 0..5 {
                if bits & (0x10 >> col) != 0
                    && let Some(r) = Rect::from_xywh(
                        gx + col as f32 * scale,
                        y + row as f32 * scale,
                        scale,
                        scale,
                    )
                {
                    pm.fill_rect(r, &p, Transform::identity(), None);
                }
            }
        }
    }
}

/// True when `out` names an animated GIF (`.gif`).
pub fn is_gif(out: &Path) -> bool {
    has_extension(out, "gif")
}

/// True when `out` names a contact sheet (`.png`).
pub fn is_sheet(out: &Path) -> bool {
    has_extension(out, "png")
}

fn has_extension(out: &Path, ext: &str) -> bool {
    out.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case(ext))
}

/// The ordinals (among `total` frames) of a contact sheet of `k` frames: the first, the
/// last, and the others evenly in between (fewer if the recording is shorter).
pub fn sheet_picks(total: u64, k: u32) -> Vec<u64> {
    let k = u64::from(k).min(total);
    if k <= 1 {
        return (0..k).collect();
    }
    let mut picks: Vec<u64> = (0..k)
        .map(|i| ((i * (total - 1)) as f64 / (k - 1) as f64).round() as u64)
        .collect();
    picks.dedup();
    picks
}

/// Largest side of a contact sheet, px.
const MAX_SHEET_SIDE: u64 = 16_384;

/// Frames rendered in one parallel batch (bounds memory on long recordings).
const BATCH: usize = 32;

/// Renders a recording (any format `dataset::open` reads) to an animated GIF (`out`
/// ends in `.gif`), to one contact sheet (`out` ends in `.png`: `sheet_frames` frames
/// spread evenly, `sheet_columns` per row, in reading order) or to
/// `out/frame_NNNNN.png` (created if missing; NNNNN is the frame index). Every output
/// file is written atomically. `progress(done, total)` counts
/// rendered frames.
///
/// # Errors
/// Reading the recording, bad options, an empty recording, or writing/encoding outputs.
pub fn render_recording(
    input: &Path,
    out: &Path,
    opts: &RenderOptions,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<RenderSummary, RenderError> {
    check_options(opts)?;
    let read = ReadOptions::default();
    // Pass 1: bounds and frame count, so the cameras stay fixed.
    let mut src = dataset::open(input, &read)?;
    let mut bounds = Bounds::empty();
    let mut count = 0u64;
    for f in src.by_ref() {
        let f = f?;
        if count.is_multiple_of(u64::from(opts.every)) {
            bounds.add_frame(&f);
        }
        count += 1;
    }
    if count == 0 {
        return Err(RenderError::Empty(input.to_owned()));
    }
    let header = src.header().clone();
    drop(src);
    let renderer = Renderer::new(&header, bounds, opts)?;
    let kept = count.div_ceil(u64::from(opts.every));
    let gif = is_gif(out);
    let sheet = is_sheet(out);
    // For a sheet, which of the kept frames go on it (ordinals among the kept ones).
    let picks = sheet.then(|| sheet_picks(kept, opts.sheet_frames));
    let total = picks.as_ref().map_or(kept, |p| p.len() as u64);
    let (w, h) = (opts.width, opts.height);
    let mut sink: Box<dyn FrameSink> = if let Some(picks) = &picks {
        let columns = opts.sheet_columns.min(picks.len() as u32);
        let rows = (picks.len() as u32).div_ceil(columns);
        let (sw, sh) = (u64::from(columns * w), u64::from(rows * h));
        if sw > MAX_SHEET_SIDE || sh > MAX_SHEET_SIDE {
            return Err(RenderError::Options(format!(
                "a contact sheet of {} frames, {columns} per row, at {w}x{h} would be \
                 {sw}x{sh} px (at most {MAX_SHEET_SIDE} per side): lower --size, \
                 --sheet-frames or --sheet-columns",
                picks.len()
            )));
        }
        Box::new(SheetSink {
            file: out.to_owned(),
            tiles: Vec::with_capacity(picks.len()),
            tile: (w, h),
            columns,
            rows,
        })
    } else if gif {
        let rate = if header.sample_rate_hz > 0.0 {
            header.sample_rate_hz
        } else {
            10.0
        };
        let delay = ((100.0 * f64::from(opts.every) / rate).round() as u16).max(2);
        Box::new(GifSink::create(out, w, h, delay)?)
    } else {
        std::fs::create_dir_all(out).map_err(|source| RenderError::Io {
            file: out.to_owned(),
            source,
        })?;
        Box::new(PngSink {
            dir: out.to_owned(),
            bytes: 0,
        })
    };
    // Pass 2: render in batches, in parallel within a batch, written in order.
    let mut src = dataset::open(input, &read)?;
    let mut done = 0u64;
    let mut ordinal = 0u64;
    let mut kept_ordinal = 0u64;
    loop {
        let mut batch = Vec::with_capacity(BATCH);
        for f in src.by_ref() {
            let f = f?;
            let mut keep = ordinal.is_multiple_of(u64::from(opts.every));
            ordinal += 1;
            if keep {
                if let Some(picks) = &picks {
                    keep = picks.binary_search(&kept_ordinal).is_ok();
                }
                kept_ordinal += 1;
            }
            if keep {
                batch.push(f);
                if batch.len() == BATCH {
                    break;
                }
            }
        }
        if batch.is_empty() {
            break;
        }
        let encoded: Vec<Encoded> = batch
            .par_iter()
            .map(|f| sink.encode(f.index, renderer.render(f)))
            .collect::<Result<_, _>>()?;
        for e in encoded {
            sink.write(e)?;
            done += 1;
            progress(done, total);
        }
    }
    let bytes = sink.finish()?;
    Ok(RenderSummary {
        frames: done,
        recording_frames: count,
        size: [w, h],
        output: out.to_owned(),
        gif,
        sheet,
        bytes,
    })
}

/// A frame ready to write: GIF frame, PNG bytes, or a contact sheet's tile.
enum Encoded {
    Gif(gif::Frame<'static>),
    Png(u32, Vec<u8>),
    Tile(Pixmap),
}

trait FrameSink: Send + Sync {
    /// Encodes a frame (runs in parallel).
    fn encode(&self, index: u32, image: Pixmap) -> Result<Encoded, RenderError>;
    /// Writes an encoded frame (in order).
    fn write(&mut self, e: Encoded) -> Result<(), RenderError>;
    /// Finishes the output; returns bytes written.
    fn finish(self: Box<Self>) -> Result<u64, RenderError>;
}

struct GifSink {
    file: PathBuf,
    encoder: Option<gif::Encoder<AtomicFile>>,
    width: u16,
    height: u16,
    delay: u16,
}

impl GifSink {
    fn create(out: &Path, w: u32, h: u32, delay: u16) -> Result<Self, RenderError> {
        let io = |source| RenderError::Io {
            file: out.to_owned(),
            source,
        };
        let enc_err = |e: gif::EncodingError| RenderError::Encode {
            file: out.to_owned(),
            msg: e.to_string(),
        };
        let (width, height) = (w as u16, h as u16);
        let file = AtomicFile::create(out).map_err(io)?;
        let mut encoder = gif::Encoder::new(file, width, height, &[]).map_err(enc_err)?;
        encoder.set_repeat(gif::Repeat::Infinite).map_err(enc_err)?;
        Ok(Self {
            file: out.to_owned(),
            encoder: Some(encoder),
            width,
            height,
            delay,
        })
    }
}

impl FrameSink for GifSink {
    fn encode(&self, _index: u32, image: Pixmap) -> Result<Encoded, RenderError> {
        // Opaque pixels: premultiplied RGBA is plain RGBA. NeuQuant at speed 10 is
        // deterministic and keeps the shading smooth.
        let mut rgba = image.take();
        let mut f = gif::Frame::from_rgba_speed(self.width, self.height, &mut rgba, 10);
        f.delay = self.delay;
        Ok(Encoded::Gif(f))
    }

    fn write(&mut self, e: Encoded) -> Result<(), RenderError> {
        if let (Encoded::Gif(f), Some(enc)) = (e, self.encoder.as_mut()) {
            enc.write_frame(&f).map_err(|e| RenderError::Encode {
                file: self.file.clone(),
                msg: e.to_string(),
            })?;
        }
        Ok(())
    }

    fn finish(mut self: Box<Self>) -> Result<u64, RenderError> {
        let enc = self.encoder.take().expect("finish is called once");
        let mut file = enc.into_inner().map_err(|e| RenderError::Encode {
            file: self.file.clone(),
            msg: e.to_string(),
        })?;
        let io = |source| RenderError::Io {
            file: self.file.clone(),
            source,
        };
        file.flush().map_err(io)?;
        file.commit().map_err(io)?;
        Ok(std::fs::metadata(&self.file).map(|m| m.len()).unwrap_or(0))
    }
}

struct PngSink {
    dir: PathBuf,
    bytes: u64,
}

impl PngSink {
    fn path(&self, index: u32) -> PathBuf {
        self.dir.join(format!("frame_{index:05}.png"))
    }
}

impl FrameSink for PngSink {
    fn encode(&self, index: u32, image: Pixmap) -> Result<Encoded, RenderError> {
        let bytes = image.encode_png().map_err(|e| RenderError::Encode {
            file: self.path(index),
            msg: e.to_string(),
        })?;
        Ok(Encoded::Png(index, bytes))
    }

    fn write(&mut self, e: Encoded) -> Result<(), RenderError> {
        if let Encoded::Png(index, bytes) = e {
            let path = self.path(index);
            let io = |source| RenderError::Io {
                file: path.clone(),
                source,
            };
            let mut f = AtomicFile::create(&path).map_err(io)?;
            f.write_all(&bytes).map_err(io)?;
            f.commit().map_err(io)?;
            self.bytes += bytes.len() as u64;
        }
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<u64, RenderError> {
        Ok(self.bytes)
    }
}

/// One PNG of tiles, `columns` per row, composed when every tile is in.
struct SheetSink {
    file: PathBuf,
    tiles: Vec<Pixmap>,
    tile: (u32, u32),
    columns: u32,
    rows: u32,
}

impl FrameSink for SheetSink {
    fn encode(&self, _index: u32, image: Pixmap) -> Result<Encoded, RenderError> {
        Ok(Encoded::Tile(image))
    }

    fn write(&mut self, e: Encoded) -> Result<(), RenderError> {
        if let Encoded::Tile(p) = e {
            self.tiles.push(p);
        }
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<u64, RenderError> {
        let (w, h) = self.tile;
        let too_big = || RenderError::Options("contact sheet too large".into());
        let mut sheet = Pixmap::new(self.columns * w, self.rows * h).ok_or_else(too_big)?;
        sheet.fill(Color::WHITE);
        for (i, t) in self.tiles.iter().enumerate() {
            let (c, r) = (i as u32 % self.columns, i as u32 / self.columns);
            sheet.draw_pixmap(
                (c * w) as i32,
                (r * h) as i32,
                t.as_ref(),
                &PixmapPaint::default(),
                Transform::identity(),
                None,
            );
        }
        let bytes = sheet.encode_png().map_err(|e| RenderError::Encode {
            file: self.file.clone(),
            msg: e.to_string(),
        })?;
        let io = |source| RenderError::Io {
            file: self.file.clone(),
            source,
        };
        let mut f = AtomicFile::create(&self.file).map_err(io)?;
        f.write_all(&bytes).map_err(io)?;
        f.commit().map_err(io)?;
        Ok(bytes.len() as u64)
    }
}

/// Text summary of a render (for the CLI).
pub fn render_summary(s: &RenderSummary) -> String {
    format!(
        "wrote {} {} of {} frames at {}x{} to {} ({} bytes)\n",
        s.frames,
        if s.gif {
            "GIF frames"
        } else if s.sheet {
            "frames on a contact sheet"
        } else {
            "PNG frames"
        },
        s.recording_frames,
        s.size[0],
        s.size[1],
        s.output.display(),
        s.bytes
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sheet_picks_spread_from_first_to_last() {
        assert_eq!(sheet_picks(76, 4), vec![0, 25, 50, 75]);
        assert_eq!(sheet_picks(3, 8), vec![0, 1, 2]);
        assert_eq!(sheet_picks(10, 1), vec![0]);
        assert_eq!(sheet_picks(0, 8), Vec::<u64>::new());
        let none = RenderOptions {
            sheet_frames: 0,
            ..RenderOptions::default()
        };
        assert!(matches!(check_options(&none), Err(RenderError::Options(_))));
    }

    #[test]
    fn font_covers_the_time_label() {
        for c in "t=0123456789.sLR-:".chars() {
            assert!(glyph(c).iter().any(|&b| b != 0), "{c}");
            assert!(glyph(c).iter().all(|&b| b < 0x20), "{c}");
        }
        assert_eq!(glyph('?'), [0; 7]);
    }

    #[test]
    fn renders_a_flat_napkin_with_both_colours_of_shading() {
        let header = dataset::Header::napkin();
        let rest: Vec<[f32; 3]> = (0..400)
            .map(|p| header.cloth.grid_rest_position(p))
            .collect();
        let mut f = Frame::new(0, 0, rest);
        f.update_grasp_positions(&header.grasp_points);
        let mut b = Bounds::empty();
        b.add_frame(&f);
        let opts = RenderOptions {
            view: View::Top,
            ..RenderOptions::default()
        };
        let r = Renderer::new(&header, b, &opts).expect("valid size");
        let img = r.render(&f);
        // The centre of the top view is cloth (front colour: blue dominates).
        let p = img.pixel(320, 180).expect("inside");
        assert!(p.blue() > p.red() + 40, "{p:?}");
        // A corner of the image is background, not cloth.
        let q = img.pixel(2, 358).expect("inside");
        assert!(q.red() > 200 && q.green() > 200, "{q:?}");
    }
}
