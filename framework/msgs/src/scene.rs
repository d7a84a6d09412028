//! Foxglove's 3-D scene schemas as ROS 2 messages: `foxglove_msgs/msg/SceneUpdate` and
//! `foxglove_msgs/msg/FrameTransforms`, field for field as the `foxglove_msgs` ROS 2
//! package 3.x defines them (the well-known schemas of the Foxglove SDK, in their
//! `ros2msg` form), so that Foxglove's 3-D panel draws a scene port live and from a
//! recording, and a scene is recorded, sent between hosts and replayed like any port.
//!
//! Neither Foxglove type has a `std_msgs/Header`; every supple message has one, so
//! [`SceneUpdate::header`] and [`FrameTransforms::header`] hold the update's stamp
//! beside the wire fields. It is not encoded (each entity and transform carries its own
//! `timestamp`); decoding sets it from the first entity's, deletion's or transform's
//! timestamp.

use crate::cdr::{CdrError, CdrReader, CdrWriter};
use crate::messages::variant_of_msg;
use crate::{Header, Message, Msg, MsgType, Point, Pose, Quaternion, Time, Vector3};
use serde::{Deserialize, Serialize};

/// `foxglove_msgs/msg/Color`: RGBA, each 0 to 1.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

impl Color {
    /// A colour from its four channels.
    pub const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
        Color { r, g, b, a }
    }
}

/// `foxglove_msgs/msg/KeyValuePair`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct KeyValuePair {
    pub key: String,
    pub value: String,
}

/// `foxglove_msgs/msg/ArrowPrimitive`: an arrow along the pose's +x axis.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct ArrowPrimitive {
    pub pose: Pose,
    pub shaft_length: f64,
    pub shaft_diameter: f64,
    pub head_length: f64,
    pub head_diameter: f64,
    pub color: Color,
}

/// `foxglove_msgs/msg/CubePrimitive` and `SpherePrimitive` (the same fields): a box or an
/// ellipsoid whose `size` is its full extent along the pose's axes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct ShapePrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

/// `foxglove_msgs/msg/CylinderPrimitive`: along the pose's z axis, `size` its bounding box.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct CylinderPrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub bottom_scale: f64,
    pub top_scale: f64,
    pub color: Color,
}

/// `foxglove_msgs/msg/LinePrimitive`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct LinePrimitive {
    /// `LINE_STRIP` 0, `LINE_LOOP` 1, `LINE_LIST` 2 (the field `type`).
    pub kind: u8,
    pub pose: Pose,
    pub thickness: f64,
    pub scale_invariant: bool,
    pub points: Vec<Point>,
    pub color: Color,
    pub colors: Vec<Color>,
    pub indices: Vec<u32>,
}

/// `foxglove_msgs/msg/TriangleListPrimitive`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct TriangleListPrimitive {
    pub pose: Pose,
    pub points: Vec<Point>,
    pub color: Color,
    pub colors: Vec<Color>,
    pub indices: Vec<u32>,
}

/// `foxglove_msgs/msg/TextPrimitive`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct TextPrimitive {
    pub pose: Pose,
    pub billboard: bool,
    pub font_size: f64,
    pub scale_invariant: bool,
    pub color: Color,
    pub text: String,
}

/// `foxglove_msgs/msg/ModelPrimitive`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct ModelPrimitive {
    pub pose: Pose,
    pub scale: Vector3,
    pub color: Color,
    pub override_color: bool,
    pub url: String,
    pub media_type: String,
    pub data: Vec<u8>,
}

/// `foxglove_msgs/msg/SceneEntity`: primitives that share one frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct SceneEntity {
    pub timestamp: Time,
    pub frame_id: String,
    /// An entity replaces the one of the same id on its topic.
    pub id: String,
    /// Zero: shown until replaced or deleted (a `builtin_interfaces/Duration`).
    pub lifetime: Time,
    pub frame_locked: bool,
    pub metadata: Vec<KeyValuePair>,
    pub arrows: Vec<ArrowPrimitive>,
    pub cubes: Vec<ShapePrimitive>,
    pub spheres: Vec<ShapePrimitive>,
    pub cylinders: Vec<CylinderPrimitive>,
    pub lines: Vec<LinePrimitive>,
    pub triangles: Vec<TriangleListPrimitive>,
    pub texts: Vec<TextPrimitive>,
    pub models: Vec<ModelPrimitive>,
}

/// `foxglove_msgs/msg/SceneEntityDeletion`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct SceneEntityDeletion {
    pub timestamp: Time,
    /// `MATCHING_ID` 0 (the entity `id`), `ALL` 1 (the field `type`).
    pub kind: u8,
    pub id: String,
}

/// `foxglove_msgs/msg/SceneUpdate`: entities to add or replace, and ones to delete.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SceneUpdate {
    /// The update's stamp, not on the wire (see the module's documentation).
    pub header: Header,
    /// Entities removed before `entities` are added.
    pub deletions: Vec<SceneEntityDeletion>,
    /// Entities added or replaced.
    pub entities: Vec<SceneEntity>,
}

/// `foxglove_msgs/msg/FrameTransform`: where `child_frame_id` is in `parent_frame_id`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct FrameTransform {
    pub timestamp: Time,
    pub parent_frame_id: String,
    pub child_frame_id: String,
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// `foxglove_msgs/msg/FrameTransforms`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FrameTransforms {
    /// The transforms' stamp, not on the wire (see the module's documentation).
    pub header: Header,
    /// The transforms.
    pub transforms: Vec<FrameTransform>,
}

// ---- the codec: fields in the order of the .msg definitions ----

fn w_time(w: &mut CdrWriter<'_>, t: &Time) {
    w.i32(t.sec);
    w.u32(t.nanosec);
}
fn r_time(r: &mut CdrReader<'_>, what: &'static str) -> Result<Time, CdrError> {
    Ok(Time { sec: r.i32(what)?, nanosec: r.u32(what)? })
}
fn w_xyz(w: &mut CdrWriter<'_>, v: [f64; 3]) {
    w.f64_array(&v);
}
fn r_xyz(r: &mut CdrReader<'_>, what: &'static str) -> Result<[f64; 3], CdrError> {
    r.f64_array::<3>(what)
}
fn w_color(w: &mut CdrWriter<'_>, c: &Color) {
    w.f64_array(&[c.r, c.g, c.b, c.a]);
}
fn r_color(r: &mut CdrReader<'_>) -> Result<Color, CdrError> {
    let [r_, g, b, a] = r.f64_array::<4>("color")?;
    Ok(Color { r: r_, g, b, a })
}
fn w_seq<T>(w: &mut CdrWriter<'_>, v: &[T], each: impl Fn(&mut CdrWriter<'_>, &T)) {
    w.u32(v.len() as u32);
    for x in v {
        each(w, x);
    }
}
/// A sequence of `min_bytes`-or-larger elements: the count is checked against what remains
/// before anything is allocated.
fn r_seq<T>(
    r: &mut CdrReader<'_>,
    min_bytes: usize,
    what: &'static str,
    each: impl Fn(&mut CdrReader<'_>) -> Result<T, CdrError>,
) -> Result<Vec<T>, CdrError> {
    let n = r.count(min_bytes, what)?;
    let mut v = Vec::with_capacity(n);
    for _ in 0..n {
        v.push(each(r)?);
    }
    Ok(v)
}
fn w_points(w: &mut CdrWriter<'_>, v: &[Point]) {
    w_seq(w, v, |w, p| w_xyz(w, p.to_array()));
}
fn r_points(r: &mut CdrReader<'_>) -> Result<Vec<Point>, CdrError> {
    r_seq(r, 24, "points", |r| Ok(Point::from_array(r_xyz(r, "points")?)))
}
fn w_colors(w: &mut CdrWriter<'_>, v: &[Color]) {
    w_seq(w, v, w_color);
}
fn r_colors(r: &mut CdrReader<'_>) -> Result<Vec<Color>, CdrError> {
    r_seq(r, 32, "colors", r_color)
}

fn w_shape(w: &mut CdrWriter<'_>, s: &ShapePrimitive) {
    s.pose.write(w);
    w_xyz(w, s.size.to_array());
    w_color(w, &s.color);
}
fn r_shape(r: &mut CdrReader<'_>) -> Result<ShapePrimitive, CdrError> {
    Ok(ShapePrimitive {
        pose: Pose::read(r, "pose.position", "pose.orientation")?,
        size: Vector3::from_array(r_xyz(r, "size")?),
        color: r_color(r)?,
    })
}

fn w_entity(w: &mut CdrWriter<'_>, e: &SceneEntity) {
    w_time(w, &e.timestamp);
    w.string(&e.frame_id);
    w.string(&e.id);
    w_time(w, &e.lifetime);
    w.bool(e.frame_locked);
    w_seq(w, &e.metadata, |w, kv| {
        w.string(&kv.key);
        w.string(&kv.value);
    });
    w_seq(w, &e.arrows, |w, a| {
        a.pose.write(w);
        w.f64_array(&[a.shaft_length, a.shaft_diameter, a.head_length, a.head_diameter]);
        w_color(w, &a.color);
    });
    w_seq(w, &e.cubes, w_shape);
    w_seq(w, &e.spheres, w_shape);
    w_seq(w, &e.cylinders, |w, c| {
        c.pose.write(w);
        w_xyz(w, c.size.to_array());
        w.f64(c.bottom_scale);
        w.f64(c.top_scale);
        w_color(w, &c.color);
    });
    w_seq(w, &e.lines, |w, l| {
        w.u8(l.kind);
        l.pose.write(w);
        w.f64(l.thickness);
        w.bool(l.scale_invariant);
        w_points(w, &l.points);
        w_color(w, &l.color);
        w_colors(w, &l.colors);
        w.u32_seq(&l.indices);
    });
    w_seq(w, &e.triangles, |w, t| {
        t.pose.write(w);
        w_points(w, &t.points);
        w_color(w, &t.color);
        w_colors(w, &t.colors);
        w.u32_seq(&t.indices);
    });
    w_seq(w, &e.texts, |w, t| {
        t.pose.write(w);
        w.bool(t.billboard);
        w.f64(t.font_size);
        w.bool(t.scale_invariant);
        w_color(w, &t.color);
        w.string(&t.text);
    });
    w_seq(w, &e.models, |w, m| {
        m.pose.write(w);
        w_xyz(w, m.scale.to_array());
        w_color(w, &m.color);
        w.bool(m.override_color);
        w.string(&m.url);
        w.string(&m.media_type);
        w.bytes_seq(&m.data);
    });
}

fn r_entity(r: &mut CdrReader<'_>) -> Result<SceneEntity, CdrError> {
    Ok(SceneEntity {
        timestamp: r_time(r, "entities.timestamp")?,
        frame_id: r.string("entities.frame_id")?,
        id: r.string("entities.id")?,
        lifetime: r_time(r, "entities.lifetime")?,
        frame_locked: r.bool("entities.frame_locked")?,
        metadata: r_seq(r, 10, "entities.metadata", |r| {
            Ok(KeyValuePair { key: r.string("metadata.key")?, value: r.string("metadata.value")? })
        })?,
        arrows: r_seq(r, 120, "entities.arrows", |r| {
            let pose = Pose::read(r, "pose.position", "pose.orientation")?;
            let [shaft_length, shaft_diameter, head_length, head_diameter] = r.f64_array::<4>("arrows")?;
            Ok(ArrowPrimitive { pose, shaft_length, shaft_diameter, head_length, head_diameter, color: r_color(r)? })
        })?,
        cubes: r_seq(r, 112, "entities.cubes", r_shape)?,
        spheres: r_seq(r, 112, "entities.spheres", r_shape)?,
        cylinders: r_seq(r, 128, "entities.cylinders", |r| {
            Ok(CylinderPrimitive {
                pose: Pose::read(r, "pose.position", "pose.orientation")?,
                size: Vector3::from_array(r_xyz(r, "cylinders.size")?),
                bottom_scale: r.f64("cylinders.bottom_scale")?,
                top_scale: r.f64("cylinders.top_scale")?,
                color: r_color(r)?,
            })
        })?,
        lines: r_seq(r, 110, "entities.lines", |r| {
            Ok(LinePrimitive {
                kind: r.u8("lines.type")?,
                pose: Pose::read(r, "pose.position", "pose.orientation")?,
                thickness: r.f64("lines.thickness")?,
                scale_invariant: r.bool("lines.scale_invariant")?,
                points: r_points(r)?,
                color: r_color(r)?,
                colors: r_colors(r)?,
                indices: r.u32_seq("lines.indices")?,
            })
        })?,
        triangles: r_seq(r, 100, "entities.triangles", |r| {
            Ok(TriangleListPrimitive {
                pose: Pose::read(r, "pose.position", "pose.orientation")?,
                points: r_points(r)?,
                color: r_color(r)?,
                colors: r_colors(r)?,
                indices: r.u32_seq("triangles.indices")?,
            })
        })?,
        texts: r_seq(r, 100, "entities.texts", |r| {
            Ok(TextPrimitive {
                pose: Pose::read(r, "pose.position", "pose.orientation")?,
                billboard: r.bool("texts.billboard")?,
                font_size: r.f64("texts.font_size")?,
                scale_invariant: r.bool("texts.scale_invariant")?,
                color: r_color(r)?,
                text: r.string("texts.text")?,
            })
        })?,
        models: r_seq(r, 100, "entities.models", |r| {
            Ok(ModelPrimitive {
                pose: Pose::read(r, "pose.position", "pose.orientation")?,
                scale: Vector3::from_array(r_xyz(r, "models.scale")?),
                color: r_color(r)?,
                override_color: r.bool("models.override_color")?,
                url: r.string("models.url")?,
                media_type: r.string("models.media_type")?,
                data: r.bytes_seq("models.data")?,
            })
        })?,
    })
}

fn color_finite(c: &Color) -> bool {
    [c.r, c.g, c.b, c.a].iter().all(|v| v.is_finite())
}
fn v3_finite(v: &Vector3) -> bool {
    v.to_array().iter().all(|x| x.is_finite())
}
fn points_finite(v: &[Point]) -> bool {
    v.iter().all(|p| p.to_array().iter().all(|x| x.is_finite()))
}

impl SceneEntity {
    fn all_finite(&self) -> bool {
        self.arrows.iter().all(|a| {
            a.pose.finite()
                && color_finite(&a.color)
                && [a.shaft_length, a.shaft_diameter, a.head_length, a.head_diameter].iter().all(|v| v.is_finite())
        }) && self.cubes.iter().chain(&self.spheres).all(|s| s.pose.finite() && v3_finite(&s.size) && color_finite(&s.color))
            && self.cylinders.iter().all(|c| {
                c.pose.finite() && v3_finite(&c.size) && c.bottom_scale.is_finite() && c.top_scale.is_finite() && color_finite(&c.color)
            })
            && self.lines.iter().all(|l| {
                l.pose.finite()
                    && l.thickness.is_finite()
                    && points_finite(&l.points)
                    && color_finite(&l.color)
                    && l.colors.iter().all(color_finite)
            })
            && self
                .triangles
                .iter()
                .all(|t| t.pose.finite() && points_finite(&t.points) && color_finite(&t.color) && t.colors.iter().all(color_finite))
            && self.texts.iter().all(|t| t.pose.finite() && t.font_size.is_finite() && color_finite(&t.color))
            && self.models.iter().all(|m| m.pose.finite() && v3_finite(&m.scale) && color_finite(&m.color))
    }
}

impl Message for SceneUpdate {
    const TYPE: MsgType = MsgType::SceneUpdate;
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn write_cdr(&self, w: &mut CdrWriter<'_>) {
        w_seq(w, &self.deletions, |w, d| {
            w_time(w, &d.timestamp);
            w.u8(d.kind);
            w.string(&d.id);
        });
        w_seq(w, &self.entities, w_entity);
    }
    fn read_cdr_into(&mut self, r: &mut CdrReader<'_>) -> Result<(), CdrError> {
        let deletions = r_seq(r, 13, "deletions", |r| {
            Ok(SceneEntityDeletion {
                timestamp: r_time(r, "deletions.timestamp")?,
                kind: r.u8("deletions.type")?,
                id: r.string("deletions.id")?,
            })
        })?;
        // an entity is at least its stamp, two strings, its lifetime, a bool and 9 counts
        let entities = r_seq(r, 61, "entities", r_entity)?;
        let stamp = entities.first().map(|e| e.timestamp).or(deletions.first().map(|d| d.timestamp)).unwrap_or_default();
        *self = SceneUpdate { header: Header { stamp, frame_id: String::new() }, deletions, entities };
        Ok(())
    }
    fn all_finite(&self) -> bool {
        self.entities.iter().all(SceneEntity::all_finite)
    }
    variant_of_msg!(SceneUpdate);
}

impl Message for FrameTransforms {
    const TYPE: MsgType = MsgType::FrameTransforms;
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn write_cdr(&self, w: &mut CdrWriter<'_>) {
        w_seq(w, &self.transforms, |w, t| {
            w_time(w, &t.timestamp);
            w.string(&t.parent_frame_id);
            w.string(&t.child_frame_id);
            w_xyz(w, t.translation.to_array());
            let q = &t.rotation;
            w.f64_array(&[q.x, q.y, q.z, q.w]);
        });
    }
    fn read_cdr_into(&mut self, r: &mut CdrReader<'_>) -> Result<(), CdrError> {
        let transforms = r_seq(r, 74, "transforms", |r| {
            let timestamp = r_time(r, "transforms.timestamp")?;
            let parent_frame_id = r.string("transforms.parent_frame_id")?;
            let child_frame_id = r.string("transforms.child_frame_id")?;
            let translation = Vector3::from_array(r_xyz(r, "transforms.translation")?);
            let [x, y, z, w] = r.f64_array::<4>("transforms.rotation")?;
            Ok(FrameTransform { timestamp, parent_frame_id, child_frame_id, translation, rotation: Quaternion { x, y, z, w } })
        })?;
        let stamp = transforms.first().map(|t| t.timestamp).unwrap_or_default();
        *self = FrameTransforms { header: Header { stamp, frame_id: String::new() }, transforms };
        Ok(())
    }
    fn all_finite(&self) -> bool {
        self.transforms.iter().all(|t| {
            let q = &t.rotation;
            v3_finite(&t.translation) && [q.x, q.y, q.z, q.w].iter().all(|v| v.is_finite())
        })
    }
    variant_of_msg!(FrameTransforms);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(x: f64) -> Pose {
        Pose { position: Point { x, y: 2.0, z: 3.0 }, orientation: Quaternion { x: 0.0, y: 0.0, z: 0.6, w: 0.8 } }
    }

    fn full_scene() -> SceneUpdate {
        let c = Color::rgba(0.1, 0.2, 0.3, 0.4);
        let e = SceneEntity {
            timestamp: Time { sec: 4, nanosec: 5 },
            frame_id: "base".into(),
            id: "arm".into(),
            lifetime: Time { sec: 0, nanosec: 7 },
            frame_locked: true,
            metadata: vec![KeyValuePair { key: "k".into(), value: "v".into() }],
            arrows: vec![ArrowPrimitive {
                pose: pose(1.0),
                shaft_length: 0.1,
                shaft_diameter: 0.01,
                head_length: 0.02,
                head_diameter: 0.03,
                color: c,
            }],
            cubes: vec![ShapePrimitive { pose: pose(2.0), size: Vector3 { x: 1.0, y: 2.0, z: 3.0 }, color: c }],
            spheres: vec![ShapePrimitive { pose: pose(3.0), size: Vector3 { x: 0.5, y: 0.25, z: 0.125 }, color: c }],
            cylinders: vec![CylinderPrimitive {
                pose: pose(4.0),
                size: Vector3 { x: 0.1, y: 0.1, z: 0.4 },
                bottom_scale: 1.0,
                top_scale: 0.5,
                color: c,
            }],
            lines: vec![LinePrimitive {
                kind: 2,
                pose: pose(5.0),
                thickness: 0.01,
                scale_invariant: true,
                points: vec![Point { x: 1.0, y: 0.0, z: 0.0 }, Point { x: 0.0, y: 1.0, z: 0.0 }],
                color: c,
                colors: vec![c, c],
                indices: vec![0, 1],
            }],
            triangles: vec![TriangleListPrimitive {
                pose: pose(6.0),
                points: vec![Point::default(); 3],
                color: c,
                colors: vec![],
                indices: vec![0, 1, 2],
            }],
            texts: vec![TextPrimitive {
                pose: pose(7.0),
                billboard: true,
                font_size: 12.0,
                scale_invariant: true,
                color: c,
                text: "K = 500 N/m".into(),
            }],
            models: vec![ModelPrimitive {
                pose: pose(8.0),
                scale: Vector3 { x: 1.0, y: 1.0, z: 1.0 },
                color: c,
                override_color: false,
                url: "package://x.stl".into(),
                media_type: "model/stl".into(),
                data: vec![1, 2, 3],
            }],
        };
        SceneUpdate {
            header: Header { stamp: Time { sec: 4, nanosec: 5 }, frame_id: String::new() },
            deletions: vec![SceneEntityDeletion { timestamp: Time { sec: 4, nanosec: 5 }, kind: 1, id: String::new() }],
            entities: vec![e.clone(), SceneEntity { id: "second".into(), ..e }],
        }
    }

    #[test]
    fn a_scene_with_every_primitive_round_trips() {
        let s = full_scene();
        let bytes = s.to_cdr();
        assert_eq!(SceneUpdate::from_cdr(&bytes).unwrap(), s);
        let t = FrameTransforms {
            header: Header { stamp: Time { sec: 1, nanosec: 2 }, frame_id: String::new() },
            transforms: vec![FrameTransform {
                timestamp: Time { sec: 1, nanosec: 2 },
                parent_frame_id: "base".into(),
                child_frame_id: "link_3".into(),
                translation: Vector3 { x: 0.1, y: 0.2, z: 0.3 },
                rotation: Quaternion { x: 0.0, y: 0.6, z: 0.0, w: 0.8 },
            }],
        };
        assert_eq!(FrameTransforms::from_cdr(&t.to_cdr()).unwrap(), t);
    }

    #[test]
    fn every_cut_of_a_scene_is_an_error_not_a_panic() {
        let bytes = full_scene().to_cdr();
        for n in 0..bytes.len() {
            assert!(SceneUpdate::from_cdr(&bytes[..n]).is_err(), "a payload cut at {n} of {} bytes decoded", bytes.len());
        }
        // a count that the payload cannot hold is refused before anything is allocated
        let mut huge = crate::cdr::CDR_LE_HEADER.to_vec();
        huge.extend_from_slice(&0u32.to_le_bytes());
        huge.extend_from_slice(&u32::MAX.to_le_bytes());
        let e = SceneUpdate::from_cdr(&huge).unwrap_err();
        assert!(e.to_string().contains("entities"), "{e}");
    }

    #[test]
    fn a_nan_anywhere_in_a_scene_is_seen() {
        let mut s = full_scene();
        assert!(s.all_finite());
        s.entities[1].lines[0].points[1].y = f64::NAN;
        assert!(!s.all_finite());
        let mut s = full_scene();
        s.entities[0].spheres[0].size.z = f64::INFINITY;
        assert!(!s.all_finite());
    }
}
