//! The visual channels: Foxglove well-known protobuf schemas plus two small JSON
//! channels, built from a [`Frame`]. Nothing here is read back; the lossless channel is
//! the source of truth.

use std::io::Write;

use foxglove::Encode;
use foxglove::schemas::{
    Color, FrameTransform, Point3, Pose, PoseInFrame, Quaternion, SceneEntity, SceneUpdate,
    Timestamp, TriangleListPrimitive, Vector3,
};

use crate::model::{Frame, Header, Holder, UpAxis};

/// Foxglove's fixed frame (z up).
pub(crate) const WORLD_FRAME: &str = "world";
/// The frame of y-up data, placed under [`WORLD_FRAME`] by one static transform.
pub(crate) const VR_STAGE_FRAME: &str = "vr_stage";

const CLOTH_COLOR: Color = Color {
    r: 0.27,
    g: 0.51,
    b: 0.71,
    a: 1.0,
};
const GRASPED_COLOR: Color = Color {
    r: 1.0,
    g: 0.55,
    b: 0.0,
    a: 1.0,
};

/// JSON schema of `/controllers`.
pub(crate) const CONTROLLERS_SCHEMA: &str = r##"{"title":"clothtool.Controllers","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"frame":{"type":"integer"},"left":{"$ref":"#/$defs/controller"},"right":{"$ref":"#/$defs/controller"}},"$defs":{"controller":{"type":"object","properties":{"trigger":{"type":"number"},"grip":{"type":"boolean"},"trackpad":{"type":"boolean"},"trackpad_x":{"type":"number"},"trackpad_y":{"type":"number"},"tracked":{"type":"boolean"}}}}}"##;

/// JSON schema of `/grasped`.
pub(crate) const GRASPED_SCHEMA: &str = r##"{"title":"clothtool.Grasped","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"frame":{"type":"integer"},"any":{"type":"boolean"},"held":{"type":"integer","description":"number of grasp points held"},"holders":{"type":"object","description":"per grasp point: 0 none, 1 left, 2 right","additionalProperties":{"type":"integer"}}}}"##;

/// The frame the recording's coordinates live in.
pub(crate) fn data_frame(header: &Header) -> &'static str {
    match header.up_axis {
        UpAxis::Z => WORLD_FRAME,
        UpAxis::Y => VR_STAGE_FRAME,
    }
}

/// Display coordinates are rounded to a 2^-10 m (0.98 mm) grid, finer than the
/// cloth's 3 mm thickness: invisible in the 3D panel, and the zeroed low mantissa
/// bytes compress well (a simulated napkin's `/cloth` is about a third smaller than
/// at 2^-12 m, which takes its MCAP past 10x smaller than its XML). The lossless
/// channel keeps the exact values.
pub(crate) const DISPLAY_GRID_M: f64 = 1.0 / 1024.0;

fn quantize(v: f32) -> f64 {
    (f64::from(v) / DISPLAY_GRID_M).round() * DISPLAY_GRID_M
}

pub(crate) fn timestamp(t_ns: u64) -> Timestamp {
    let sec = u32::try_from(t_ns / 1_000_000_000).unwrap_or(u32::MAX);
    Timestamp::new(sec, (t_ns % 1_000_000_000) as u32)
}

/// The static world <- vr_stage transform for y-up data: +90 degrees about x maps
/// the stage's y (up) onto the world's z.
pub(crate) fn up_axis_transform(t_ns: u64) -> FrameTransform {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    FrameTransform {
        timestamp: Some(timestamp(t_ns)),
        parent_frame_id: WORLD_FRAME.to_owned(),
        child_frame_id: VR_STAGE_FRAME.to_owned(),
        translation: Some(Vector3 {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        }),
        rotation: Some(Quaternion {
            x: h,
            y: 0.0,
            z: 0.0,
            w: h,
        }),
    }
}

fn pose(position: [f32; 3], q: [f32; 4]) -> Pose {
    Pose {
        position: Some(Vector3 {
            x: f64::from(position[0]),
            y: f64::from(position[1]),
            z: f64::from(position[2]),
        }),
        orientation: Some(Quaternion {
            x: f64::from(q[0]),
            y: f64::from(q[1]),
            z: f64::from(q[2]),
            w: f64::from(q[3]),
        }),
    }
}

/// Builds a frame's visual messages, reusing buffers between frames.
pub(crate) struct VisualEncoder {
    frame_id: &'static str,
    indices: Vec<u32>,
    grasped: Vec<bool>,
    scene: SceneUpdate,
}

impl VisualEncoder {
    pub(crate) fn new(header: &Header) -> Self {
        let indices = header.cloth.triangles.iter().flatten().copied().collect();
        let frame_id = data_frame(header);
        let entity = SceneEntity {
            frame_id: frame_id.to_owned(),
            id: "cloth".to_owned(),
            frame_locked: true,
            triangles: vec![TriangleListPrimitive {
                pose: Some(pose([0.0; 3], [0.0, 0.0, 0.0, 1.0])),
                ..TriangleListPrimitive::default()
            }],
            ..SceneEntity::default()
        };
        VisualEncoder {
            frame_id,
            indices,
            grasped: vec![false; header.cloth.particle_count as usize],
            scene: SceneUpdate {
                deletions: Vec::new(),
                entities: vec![entity],
            },
        }
    }

    /// `/cloth`: the mesh, vertices of held grasp points in orange.
    pub(crate) fn cloth(&mut self, header: &Header, frame: &Frame, out: &mut Vec<u8>) {
        self.grasped.iter_mut().for_each(|g| *g = false);
        let mut any = false;
        for (state, def) in frame.grasp_points.iter().zip(&header.grasp_points) {
            if state.holder != Holder::None {
                for &p in &def.particles {
                    if let Some(g) = self.grasped.get_mut(p as usize) {
                        *g = true;
                        any = true;
                    }
                }
            }
        }
        let entity = &mut self.scene.entities[0];
        entity.timestamp = Some(timestamp(frame.t_ns));
        let tri = &mut entity.triangles[0];
        tri.points.clear();
        tri.points.extend(frame.positions.iter().map(|x| Point3 {
            x: quantize(x[0]),
            y: quantize(x[1]),
            z: quantize(x[2]),
        }));
        tri.indices.clone_from(&self.indices);
        tri.colors.clear();
        if any {
            tri.color = None;
            tri.colors.extend(
                self.grasped
                    .iter()
                    .map(|&g| if g { GRASPED_COLOR } else { CLOTH_COLOR }),
            );
        } else {
            tri.color = Some(CLOTH_COLOR);
        }
        encode(&self.scene, out);
    }

    /// A `foxglove.PoseInFrame` (controllers, grasp points).
    pub(crate) fn pose(&self, t_ns: u64, position: [f32; 3], q: [f32; 4], out: &mut Vec<u8>) {
        let msg = PoseInFrame {
            timestamp: Some(timestamp(t_ns)),
            frame_id: self.frame_id.to_owned(),
            pose: Some(pose(position, q)),
        };
        encode(&msg, out);
    }
}

pub(crate) fn encode<M: Encode>(msg: &M, out: &mut Vec<u8>) {
    msg.encode(out)
        .expect("a Vec grows to fit any protobuf message");
}

fn push_ts(out: &mut Vec<u8>, t_ns: u64) {
    let ts = timestamp(t_ns);
    write!(
        out,
        "{{\"timestamp\":{{\"sec\":{},\"nsec\":{}}}",
        ts.sec(),
        ts.nsec()
    )
    .expect("writing to a Vec cannot fail");
}

fn push_num(out: &mut Vec<u8>, v: f32) {
    // Only finite values reach here (the writer checks frames first).
    out.extend_from_slice(ryu::Buffer::new().format_finite(v).as_bytes());
}

/// `/controllers`: trigger values and buttons of both controllers.
pub(crate) fn controllers_json(frame: &Frame, out: &mut Vec<u8>) {
    push_ts(out, frame.t_ns);
    write!(out, ",\"frame\":{}", frame.index).expect("Vec write");
    for (side, c) in ["left", "right"].iter().zip(&frame.controllers) {
        write!(out, ",\"{side}\":{{\"trigger\":").expect("Vec write");
        push_num(out, c.trigger);
        write!(
            out,
            ",\"grip\":{},\"trackpad\":{},\"trackpad_x\":",
            c.grip, c.trackpad
        )
        .expect("Vec write");
        push_num(out, c.trackpad_axis[0]);
        out.extend_from_slice(b",\"trackpad_y\":");
        push_num(out, c.trackpad_axis[1]);
        write!(out, ",\"tracked\":{}}}", c.tracked).expect("Vec write");
    }
    out.push(b'}');
}

/// `/grasped`: who holds each grasp point.
pub(crate) fn grasped_json(header: &Header, frame: &Frame, out: &mut Vec<u8>) {
    push_ts(out, frame.t_ns);
    let held = frame
        .grasp_points
        .iter()
        .filter(|g| g.holder != Holder::None)
        .count();
    write!(
        out,
        ",\"frame\":{},\"any\":{},\"held\":{held},\"holders\":{{",
        frame.index,
        held > 0
    )
    .expect("Vec write");
    for (i, (state, def)) in frame
        .grasp_points
        .iter()
        .zip(&header.grasp_points)
        .enumerate()
    {
        if i > 0 {
            out.push(b',');
        }
        out.push(b'"');
        json_escape_into(&def.name, out);
        write!(out, "\":{}", state.holder.code()).expect("Vec write");
    }
    out.extend_from_slice(b"}}");
}

fn json_escape_into(s: &str, out: &mut Vec<u8>) {
    for ch in s.chars() {
        match ch {
            '"' => out.extend_from_slice(b"\\\""),
            '\\' => out.extend_from_slice(b"\\\\"),
            c if (c as u32) < 0x20 => {
                write!(out, "\\u{:04x}", c as u32).expect("Vec write");
            }
            c => {
                let mut b = [0u8; 4];
                out.extend_from_slice(c.encode_utf8(&mut b).as_bytes());
            }
        }
    }
}

/// A topic-safe form of a grasp point name (`/grasp_points/<name>`).
pub(crate) fn topic_name(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_channels_are_valid_json() {
        let h = Header::napkin();
        let mut f = Frame::new(3, 1_500_000_000, vec![[0.0; 3]; 400]);
        f.grasp_points[2].holder = Holder::Left;
        let mut out = Vec::new();
        controllers_json(&f, &mut out);
        let v: serde_json::Value = serde_json::from_slice(&out).expect("controllers json");
        assert_eq!(v["timestamp"]["sec"], 1);
        assert_eq!(v["timestamp"]["nsec"], 500_000_000);
        assert_eq!(v["left"]["trigger"], 0.0);
        out.clear();
        grasped_json(&h, &f, &mut out);
        let v: serde_json::Value = serde_json::from_slice(&out).expect("grasped json");
        assert_eq!(v["holders"]["c2"], 1);
        assert_eq!(v["held"], 1);
        for s in [CONTROLLERS_SCHEMA, GRASPED_SCHEMA] {
            serde_json::from_str::<serde_json::Value>(s).expect("schema is json");
        }
    }

    #[test]
    fn grasped_vertices_are_coloured() {
        let h = Header::napkin();
        let mut enc = VisualEncoder::new(&h);
        let mut f = Frame::new(0, 0, vec![[0.0; 3]; 400]);
        let mut out = Vec::new();
        enc.cloth(&h, &f, &mut out);
        assert!(enc.scene.entities[0].triangles[0].colors.is_empty());
        f.grasp_points[0].holder = Holder::Right;
        enc.cloth(&h, &f, &mut out);
        let tri = &enc.scene.entities[0].triangles[0];
        assert_eq!(tri.colors.len(), 400);
        assert_eq!(tri.colors[0], GRASPED_COLOR);
        assert_eq!(tri.colors[1], CLOTH_COLOR);
        assert_eq!(tri.indices.len(), 3 * h.cloth.triangles.len());
    }
}
