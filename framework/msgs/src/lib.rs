//! supple's message types and their wire encoding.
//!
//! Every message is a plain serde struct laid out like its ROS 2 counterpart
//! (`geometry_msgs/msg/PoseStamped`, `geometry_msgs/msg/WrenchStamped`,
//! `sensor_msgs/msg/JointState`), plus supple's own `supple_msgs/msg/Impedance`.
//! One encoding everywhere: CDR (XCDR1, little-endian, with the 4-byte encapsulation
//! header `00 01 00 00`), the encoding ROS 2 uses on the wire and in MCAP, so a Python
//! user decodes a payload with an off-the-shelf CDR reader and `ros2 bag` reads a
//! recording. Each message also carries its `ros2msg` schema text for MCAP, and its
//! REP 2011 type hash ([`type_hash`]), by which ROS 2 names its type on the wire.
//!
//! Decoding takes untrusted bytes: every read is bounds-checked, no length field
//! allocates more than the bytes that remain, and errors say where and what.
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod cdr;
mod messages;
pub mod scene;
mod schema;
pub mod type_hash;

pub use cdr::{CdrError, CdrReader, CdrWriter};
pub use messages::*;
pub use scene::{FrameTransforms, SceneUpdate};
pub use schema::ros2msg_schema;

/// A message that travels between nodes: it has a header, a CDR encoding and a schema.
pub trait Message: Clone + Default + std::fmt::Debug + PartialEq + Send + Sync + 'static {
    /// Which of supple's message types this is.
    const TYPE: MsgType;
    /// The message header (stamp and frame).
    fn header(&self) -> &Header;
    /// The message header, mutable.
    fn header_mut(&mut self) -> &mut Header;
    /// Appends the CDR body (no encapsulation header) to `w`.
    fn write_cdr(&self, w: &mut CdrWriter<'_>);
    /// Reads the CDR body (after the encapsulation header) from `r` into `self`, reusing
    /// its allocations (strings, sequences). On an error `self` holds a partly read
    /// message: decode into a scratch message, not into one a reader sees.
    fn read_cdr_into(&mut self, r: &mut CdrReader<'_>) -> Result<(), CdrError>;
    /// Reads the CDR body (after the encapsulation header) from `r` into a new message.
    fn read_cdr(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let mut m = Self::default();
        m.read_cdr_into(r)?;
        Ok(m)
    }
    /// True when every floating-point field is finite (no NaN, no infinity).
    fn all_finite(&self) -> bool;
    /// Borrows this type out of a type-erased [`Msg`], if it holds one.
    fn from_msg(msg: &Msg) -> Option<&Self>;
    /// Mutably borrows this type out of a type-erased [`Msg`], if it holds one.
    fn from_msg_mut(msg: &mut Msg) -> Option<&mut Self>;
    /// Wraps the message into a type-erased [`Msg`].
    fn into_msg(self) -> Msg;

    /// Encodes the message as a complete CDR payload (header `00 01 00 00` then body)
    /// into `buf`, reusing its allocation.
    fn encode_into(&self, buf: &mut Vec<u8>) {
        let mut w = CdrWriter::new(buf);
        self.write_cdr(&mut w);
    }
    /// Encodes the message as a new CDR payload.
    fn to_cdr(&self) -> Vec<u8> {
        let mut buf = Vec::new();
        self.encode_into(&mut buf);
        buf
    }
    /// Decodes a complete CDR payload into `self`, reusing its allocations (see
    /// [`Message::read_cdr_into`] for what an error leaves).
    fn decode_into(&mut self, bytes: &[u8]) -> Result<(), CdrError> {
        let mut r = CdrReader::new(bytes)?;
        self.read_cdr_into(&mut r)
    }
    /// Decodes a complete CDR payload (with its encapsulation header).
    fn from_cdr(bytes: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(bytes)?;
        Self::read_cdr(&mut r)
    }
}

/// The message types a port can carry.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
pub enum MsgType {
    /// `geometry_msgs/msg/PoseStamped`
    PoseStamped,
    /// `geometry_msgs/msg/WrenchStamped`
    WrenchStamped,
    /// `sensor_msgs/msg/JointState`
    JointState,
    /// `supple_msgs/msg/Impedance`
    Impedance,
    /// `foxglove_msgs/msg/SceneUpdate`: a 3-D scene for Foxglove ([`scene`])
    SceneUpdate,
    /// `foxglove_msgs/msg/FrameTransforms`: coordinate frames for Foxglove ([`scene`])
    FrameTransforms,
    /// `geometry_msgs/msg/PoseWithCovarianceStamped`
    PoseWithCovarianceStamped,
}

impl MsgType {
    /// Every message type, in a fixed order (its index is its ABI tag).
    pub const ALL: [MsgType; 7] = [
        MsgType::PoseStamped,
        MsgType::WrenchStamped,
        MsgType::JointState,
        MsgType::Impedance,
        MsgType::SceneUpdate,
        MsgType::FrameTransforms,
        MsgType::PoseWithCovarianceStamped,
    ];

    /// The short name used in pipeline files and port listings, e.g. `WrenchStamped`.
    pub fn short_name(self) -> &'static str {
        match self {
            MsgType::PoseStamped => "PoseStamped",
            MsgType::WrenchStamped => "WrenchStamped",
            MsgType::JointState => "JointState",
            MsgType::Impedance => "Impedance",
            MsgType::SceneUpdate => "SceneUpdate",
            MsgType::FrameTransforms => "FrameTransforms",
            MsgType::PoseWithCovarianceStamped => "PoseWithCovarianceStamped",
        }
    }

    /// The ROS 2 type name, e.g. `geometry_msgs/msg/WrenchStamped` (MCAP schema name).
    pub fn ros_name(self) -> &'static str {
        match self {
            MsgType::PoseStamped => "geometry_msgs/msg/PoseStamped",
            MsgType::WrenchStamped => "geometry_msgs/msg/WrenchStamped",
            MsgType::JointState => "sensor_msgs/msg/JointState",
            MsgType::Impedance => "supple_msgs/msg/Impedance",
            MsgType::SceneUpdate => "foxglove_msgs/msg/SceneUpdate",
            MsgType::FrameTransforms => "foxglove_msgs/msg/FrameTransforms",
            MsgType::PoseWithCovarianceStamped => "geometry_msgs/msg/PoseWithCovarianceStamped",
        }
    }

    /// Parses a short or a ROS 2 name (`WrenchStamped`, `geometry_msgs/msg/WrenchStamped`).
    pub fn parse(name: &str) -> Option<MsgType> {
        Self::ALL.into_iter().find(|t| t.short_name() == name || t.ros_name() == name)
    }

    /// The tag of this type at the C ABI.
    pub fn tag(self) -> u32 {
        self as u32
    }

    /// The type of an ABI tag, if it is one.
    pub fn from_tag(tag: u32) -> Option<MsgType> {
        Self::ALL.get(tag as usize).copied()
    }

    /// An empty (default) message of this type.
    pub fn default_msg(self) -> Msg {
        match self {
            MsgType::PoseStamped => Msg::PoseStamped(Default::default()),
            MsgType::WrenchStamped => Msg::WrenchStamped(Default::default()),
            MsgType::JointState => Msg::JointState(Default::default()),
            MsgType::Impedance => Msg::Impedance(Default::default()),
            MsgType::SceneUpdate => Msg::SceneUpdate(Default::default()),
            MsgType::FrameTransforms => Msg::FrameTransforms(Default::default()),
            MsgType::PoseWithCovarianceStamped => Msg::PoseWithCovarianceStamped(Default::default()),
        }
    }

    /// Decodes a CDR payload of this type into `into`, reusing its allocations when it
    /// already holds this type (a receiving host's scratch message: no allocation per
    /// sample). On an error `into` holds a partly read message.
    pub fn decode_into(self, bytes: &[u8], into: &mut Msg) -> Result<(), CdrError> {
        if into.msg_type() != self {
            *into = self.default_msg();
        }
        match into {
            Msg::PoseStamped(m) => m.decode_into(bytes),
            Msg::WrenchStamped(m) => m.decode_into(bytes),
            Msg::JointState(m) => m.decode_into(bytes),
            Msg::Impedance(m) => m.decode_into(bytes),
            Msg::SceneUpdate(m) => m.decode_into(bytes),
            Msg::FrameTransforms(m) => m.decode_into(bytes),
            Msg::PoseWithCovarianceStamped(m) => m.decode_into(bytes),
        }
    }

    /// Decodes a CDR payload of this type into a type-erased message.
    pub fn decode(self, bytes: &[u8]) -> Result<Msg, CdrError> {
        Ok(match self {
            MsgType::PoseStamped => Msg::PoseStamped(PoseStamped::from_cdr(bytes)?),
            MsgType::WrenchStamped => Msg::WrenchStamped(WrenchStamped::from_cdr(bytes)?),
            MsgType::JointState => Msg::JointState(JointState::from_cdr(bytes)?),
            MsgType::Impedance => Msg::Impedance(Impedance::from_cdr(bytes)?),
            MsgType::SceneUpdate => Msg::SceneUpdate(SceneUpdate::from_cdr(bytes)?),
            MsgType::FrameTransforms => Msg::FrameTransforms(FrameTransforms::from_cdr(bytes)?),
            MsgType::PoseWithCovarianceStamped => Msg::PoseWithCovarianceStamped(PoseWithCovarianceStamped::from_cdr(bytes)?),
        })
    }
}

impl std::fmt::Display for MsgType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.short_name())
    }
}

/// A message of any of supple's types: what a bus slot holds.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[allow(missing_docs)]
pub enum Msg {
    PoseStamped(PoseStamped),
    WrenchStamped(WrenchStamped),
    JointState(JointState),
    Impedance(Impedance),
    SceneUpdate(SceneUpdate),
    FrameTransforms(FrameTransforms),
    PoseWithCovarianceStamped(PoseWithCovarianceStamped),
}

macro_rules! msg_dispatch {
    ($self:expr, $m:ident => $e:expr) => {
        match $self {
            Msg::PoseStamped($m) => $e,
            Msg::WrenchStamped($m) => $e,
            Msg::JointState($m) => $e,
            Msg::Impedance($m) => $e,
            Msg::SceneUpdate($m) => $e,
            Msg::FrameTransforms($m) => $e,
            Msg::PoseWithCovarianceStamped($m) => $e,
        }
    };
}

impl Msg {
    /// The type of the message held.
    pub fn msg_type(&self) -> MsgType {
        match self {
            Msg::PoseStamped(_) => MsgType::PoseStamped,
            Msg::WrenchStamped(_) => MsgType::WrenchStamped,
            Msg::JointState(_) => MsgType::JointState,
            Msg::Impedance(_) => MsgType::Impedance,
            Msg::SceneUpdate(_) => MsgType::SceneUpdate,
            Msg::FrameTransforms(_) => MsgType::FrameTransforms,
            Msg::PoseWithCovarianceStamped(_) => MsgType::PoseWithCovarianceStamped,
        }
    }
    /// The header of the message held.
    pub fn header(&self) -> &Header {
        msg_dispatch!(self, m => m.header())
    }
    /// The header of the message held, mutable.
    pub fn header_mut(&mut self) -> &mut Header {
        msg_dispatch!(self, m => m.header_mut())
    }
    /// Encodes the held message as a CDR payload into `buf`, reusing its allocation.
    pub fn encode_into(&self, buf: &mut Vec<u8>) {
        msg_dispatch!(self, m => m.encode_into(buf))
    }
    /// True when every floating-point field is finite.
    pub fn all_finite(&self) -> bool {
        msg_dispatch!(self, m => m.all_finite())
    }
    /// Copies `other` into `self`, reusing allocations where the types agree.
    pub fn assign(&mut self, other: &Msg) {
        match (self, other) {
            (Msg::PoseStamped(a), Msg::PoseStamped(b)) => a.clone_from(b),
            (Msg::WrenchStamped(a), Msg::WrenchStamped(b)) => a.clone_from(b),
            (Msg::JointState(a), Msg::JointState(b)) => a.clone_from(b),
            (Msg::Impedance(a), Msg::Impedance(b)) => a.clone_from(b),
            (Msg::SceneUpdate(a), Msg::SceneUpdate(b)) => a.clone_from(b),
            (Msg::FrameTransforms(a), Msg::FrameTransforms(b)) => a.clone_from(b),
            (Msg::PoseWithCovarianceStamped(a), Msg::PoseWithCovarianceStamped(b)) => a.clone_from(b),
            (a, b) => *a = b.clone(),
        }
    }
}
