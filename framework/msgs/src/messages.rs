//! The message structs, field order as in their ROS 2 definitions.

use crate::cdr::{CdrError, CdrReader, CdrWriter};
use crate::{Message, Msg, MsgType};
use serde::{Deserialize, Serialize};

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds since the clock's epoch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds within the second, 0 ..= 999,999,999.
    pub nanosec: u32,
}

impl Time {
    /// The time `ns` nanoseconds after the epoch (negative times floor to whole seconds).
    pub fn from_nanos(ns: i64) -> Time {
        let sec = ns.div_euclid(1_000_000_000);
        let nanosec = ns.rem_euclid(1_000_000_000) as u32;
        Time { sec: sec.clamp(i32::MIN as i64, i32::MAX as i64) as i32, nanosec }
    }
    /// Nanoseconds since the epoch.
    pub fn as_nanos(&self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }
    /// Seconds since the epoch, as a float.
    pub fn as_secs_f64(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
    fn write(&self, w: &mut CdrWriter<'_>) {
        w.i32(self.sec);
        w.u32(self.nanosec);
    }
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok(Time { sec: r.i32("header.stamp.sec")?, nanosec: r.u32("header.stamp.nanosec")? })
    }
}

/// `std_msgs/msg/Header`: when and in which frame a message was measured.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When the data was measured (sim time or wall time, as the pipeline's clock).
    pub stamp: Time,
    /// The coordinate frame the data is expressed in.
    pub frame_id: String,
}

impl Header {
    fn write(&self, w: &mut CdrWriter<'_>) {
        self.stamp.write(w);
        w.string(&self.frame_id);
    }
    fn read_into(&mut self, r: &mut CdrReader<'_>) -> Result<(), CdrError> {
        self.stamp = Time::read(r)?;
        r.string_into(&mut self.frame_id, "header.frame_id")
    }
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/msg/Point`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion` (defaults to the identity, w = 1, as in ROS 2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

/// True when every value is finite: each checked, none skipped (no branch a value, so
/// that a control step's check of its outputs costs a few instructions).
#[inline]
fn finite(values: &[f64]) -> bool {
    values.iter().fold(true, |ok, v| ok & v.is_finite())
}

impl Vector3 {
    /// The vector as an array.
    pub fn to_array(&self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
    /// A vector from an array.
    pub fn from_array(a: [f64; 3]) -> Self {
        Vector3 { x: a[0], y: a[1], z: a[2] }
    }
    fn finite(&self) -> bool {
        finite(&[self.x, self.y, self.z])
    }
}

impl Point {
    /// The point as an array.
    pub fn to_array(&self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
    /// A point from an array.
    pub fn from_array(a: [f64; 3]) -> Self {
        Point { x: a[0], y: a[1], z: a[2] }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position, m.
    pub position: Point,
    /// Orientation as a unit quaternion.
    pub orientation: Quaternion,
}

impl Pose {
    /// Its CDR: the position, then the orientation (x, y, z, w).
    pub(crate) fn write(&self, w: &mut CdrWriter<'_>) {
        w.f64_array(&[self.position.x, self.position.y, self.position.z]);
        let q = &self.orientation;
        w.f64_array(&[q.x, q.y, q.z, q.w]);
    }
    /// Reads what [`Pose::write`] writes; the field names are for errors.
    pub(crate) fn read(r: &mut CdrReader<'_>, position: &'static str, orientation: &'static str) -> Result<Pose, CdrError> {
        let [x, y, z] = r.f64_array::<3>(position)?;
        let [qx, qy, qz, qw] = r.f64_array::<4>(orientation)?;
        Ok(Pose { position: Point { x, y, z }, orientation: Quaternion { x: qx, y: qy, z: qz, w: qw } })
    }
    /// True when every value is finite.
    pub fn finite(&self) -> bool {
        let (p, q) = (&self.position, &self.orientation);
        finite(&[p.x, p.y, p.z, q.x, q.y, q.z, q.w])
    }
}

/// `geometry_msgs/msg/Wrench`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Wrench {
    /// Force, N.
    pub force: Vector3,
    /// Torque, N·m.
    pub torque: Vector3,
}

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

/// `geometry_msgs/msg/PoseWithCovarianceStamped`: a pose and the 6×6 covariance of
/// (x, y, z, rotation about x, y, z), row-major.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovarianceStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The pose.
    pub pose: Pose,
    /// The covariance, 6×6 row-major (ROS's `float64[36]`).
    #[serde(with = "array36")]
    pub covariance: [f64; 36],
}

impl Default for PoseWithCovarianceStamped {
    fn default() -> Self {
        PoseWithCovarianceStamped { header: Header::default(), pose: Pose::default(), covariance: [0.0; 36] }
    }
}

/// serde for `[f64; 36]` (serde's own arrays stop at 32): a sequence of 36 numbers.
mod array36 {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    pub fn serialize<S: Serializer>(v: &[f64; 36], s: S) -> Result<S::Ok, S::Error> {
        v[..].serialize(s)
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 36], D::Error> {
        let v = Vec::<f64>::deserialize(d)?;
        let n = v.len();
        v.try_into().map_err(|_| serde::de::Error::invalid_length(n, &"36 numbers (a 6×6 covariance)"))
    }
}

/// `geometry_msgs/msg/WrenchStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct WrenchStamped {
    pub header: Header,
    pub wrench: Wrench,
}

/// `sensor_msgs/msg/JointState`: per joint name, position (rad), velocity (rad/s), effort (N·m).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

/// `supple_msgs/msg/Impedance`: one Cartesian impedance command of the learned policy.
///
/// The controller applies F = `force` + K (x_d − x) − D ẋ with K = `stiffness`; the
/// paper's policy (Rozo et al. 2013, Eq. 5 at reproduction) sends K = Σ h_i KP_i and
/// F = Σ h_i KP_i (µx_i − x) with x_d = x, so `force` already holds the spring term.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Impedance {
    /// Stamp and the frame the stiffness and force are expressed in.
    pub header: Header,
    /// Translational stiffness, 3×3 row-major, N/m.
    pub stiffness: [f64; 9],
    /// Translational damping, 3×3 row-major, N·s/m.
    pub damping: [f64; 9],
    /// Force command, N.
    pub force: Vector3,
    /// Activation weight h_i of each model component (sums to 1).
    pub activations: Vec<f64>,
    /// True when an input was older than its allowed age and the command is ramping
    /// to (or holding) the configured safe stiffness.
    pub safe_mode: bool,
}

/// The three `Message` methods that move a type in and out of its [`Msg`] variant.
macro_rules! variant_of_msg {
    ($ty:ident) => {
        fn from_msg(msg: &Msg) -> Option<&Self> {
            match msg {
                Msg::$ty(m) => Some(m),
                _ => None,
            }
        }
        fn from_msg_mut(msg: &mut Msg) -> Option<&mut Self> {
            match msg {
                Msg::$ty(m) => Some(m),
                _ => None,
            }
        }
        fn into_msg(self) -> Msg {
            Msg::$ty(self)
        }
    };
}
pub(crate) use variant_of_msg;

fn write_vec3(w: &mut CdrWriter<'_>, v: &Vector3) {
    w.f64(v.x);
    w.f64(v.y);
    w.f64(v.z);
}
fn read_vec3(r: &mut CdrReader<'_>, what: &'static str) -> Result<Vector3, CdrError> {
    Ok(Vector3 { x: r.f64(what)?, y: r.f64(what)?, z: r.f64(what)? })
}

impl Message for PoseStamped {
    const TYPE: MsgType = MsgType::PoseStamped;
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn write_cdr(&self, w: &mut CdrWriter<'_>) {
        self.header.write(w);
        self.pose.write(w);
    }
    fn read_cdr_into(&mut self, r: &mut CdrReader<'_>) -> Result<(), CdrError> {
        self.header.read_into(r)?;
        self.pose = Pose::read(r, "pose.position", "pose.orientation")?;
        Ok(())
    }
    fn all_finite(&self) -> bool {
        self.pose.finite()
    }
    variant_of_msg!(PoseStamped);
}

impl Message for PoseWithCovarianceStamped {
    const TYPE: MsgType = MsgType::PoseWithCovarianceStamped;
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn write_cdr(&self, w: &mut CdrWriter<'_>) {
        self.header.write(w);
        self.pose.write(w);
        w.f64_array(&self.covariance);
    }
    fn read_cdr_into(&mut self, r: &mut CdrReader<'_>) -> Result<(), CdrError> {
        self.header.read_into(r)?;
        self.pose = Pose::read(r, "pose.pose.position", "pose.pose.orientation")?;
        self.covariance = r.f64_array::<36>("pose.covariance")?;
        Ok(())
    }
    fn all_finite(&self) -> bool {
        self.pose.finite() & finite(&self.covariance)
    }
    variant_of_msg!(PoseWithCovarianceStamped);
}

impl Message for WrenchStamped {
    const TYPE: MsgType = MsgType::WrenchStamped;
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn write_cdr(&self, w: &mut CdrWriter<'_>) {
        self.header.write(w);
        write_vec3(w, &self.wrench.force);
        write_vec3(w, &self.wrench.torque);
    }
    fn read_cdr_into(&mut self, r: &mut CdrReader<'_>) -> Result<(), CdrError> {
        self.header.read_into(r)?;
        self.wrench.force = read_vec3(r, "wrench.force")?;
        self.wrench.torque = read_vec3(r, "wrench.torque")?;
        Ok(())
    }
    fn all_finite(&self) -> bool {
        self.wrench.force.finite() & self.wrench.torque.finite()
    }
    variant_of_msg!(WrenchStamped);
}

impl Message for JointState {
    const TYPE: MsgType = MsgType::JointState;
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn write_cdr(&self, w: &mut CdrWriter<'_>) {
        self.header.write(w);
        w.string_seq(&self.name);
        w.f64_seq(&self.position);
        w.f64_seq(&self.velocity);
        w.f64_seq(&self.effort);
    }
    fn read_cdr_into(&mut self, r: &mut CdrReader<'_>) -> Result<(), CdrError> {
        self.header.read_into(r)?;
        r.string_seq_into(&mut self.name, "name")?;
        r.f64_seq_into(&mut self.position, "position")?;
        r.f64_seq_into(&mut self.velocity, "velocity")?;
        r.f64_seq_into(&mut self.effort, "effort")
    }
    fn all_finite(&self) -> bool {
        finite(&self.position) & finite(&self.velocity) & finite(&self.effort)
    }
    variant_of_msg!(JointState);
}

impl Message for Impedance {
    const TYPE: MsgType = MsgType::Impedance;
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn write_cdr(&self, w: &mut CdrWriter<'_>) {
        self.header.write(w);
        w.f64_array(&self.stiffness);
        w.f64_array(&self.damping);
        write_vec3(w, &self.force);
        w.f64_seq(&self.activations);
        w.bool(self.safe_mode);
    }
    fn read_cdr_into(&mut self, r: &mut CdrReader<'_>) -> Result<(), CdrError> {
        self.header.read_into(r)?;
        self.stiffness = r.f64_array::<9>("stiffness")?;
        self.damping = r.f64_array::<9>("damping")?;
        self.force = read_vec3(r, "force")?;
        r.f64_seq_into(&mut self.activations, "activations")?;
        self.safe_mode = r.bool("safe_mode")?;
        Ok(())
    }
    fn all_finite(&self) -> bool {
        finite(&self.stiffness) & finite(&self.damping) & finite(&self.activations) & self.force.finite()
    }
    variant_of_msg!(Impedance);
}
