//! The measurement (KRC → remote, 916 bytes, datagram id 0x2006) and the command (remote
//! → KRC, 376 bytes, id 0x1005). Offsets are those of `../shared/PROTOCOLS.md`; each
//! section's comment gives its first byte.

/// The remote side's default UDP port.
pub const REMOTE_PORT: u16 = 49938;
/// Bytes of a measurement datagram.
pub const MEASUREMENT_LEN: usize = 916;
/// Datagram id of a measurement.
pub const MEASUREMENT_ID: u16 = 0x2006;
/// Bytes of a command datagram.
pub const COMMAND_LEN: usize = 376;
/// Datagram id of a command.
pub const COMMAND_ID: u16 = 0x1005;
/// Joints of the LWR.
pub const JOINTS: usize = 7;
/// The LWR 4+'s joint torque limits, N·m (PROTOCOLS.md): a KRC refuses a command beyond
/// them, so the sink keeps within them and the simulated KRC refuses as the real one does.
pub const TORQUE_LIMITS: [f64; JOINTS] = [176.0, 176.0, 100.0, 100.0, 100.0, 38.0, 38.0];
/// The highest joint stiffness the KRC takes, N·m/rad.
pub const MAX_JOINT_STIFFNESS: f64 = 5000.0;
/// The joint stiffness of the KRC's hold when a measurement cannot be used, N·m/rad.
pub const HOLD_STIFFNESS: f32 = 1000.0;
/// FRI orders the Jacobian's rows and a wrench's components X Y Z Rz Ry Rx (Fx Fy Fz Tz Ty
/// Tx); a model and supple order them X Y Z Rx Ry Rz. Entry i is where the other order
/// keeps entry i (the swap is its own inverse, so it serves both ways).
pub const FRI_ORDER: [usize; 6] = [0, 1, 2, 5, 4, 3];

/// FRI's 3×4 row-major pose (rotation at 0, 1, 2, 4, 5, 6, 8, 9, 10; position at 3, 7, 11).
pub fn pose_to_fri(p: &nalgebra::Isometry3<f64>) -> [f32; 12] {
    let r = p.rotation.to_rotation_matrix();
    let t = p.translation.vector;
    let mut c = [0.0f32; 12];
    for row in 0..3 {
        for col in 0..3 {
            c[row * 4 + col] = r[(row, col)] as f32;
        }
        c[row * 4 + 3] = t[row] as f32;
    }
    c
}

/// A pose from FRI's 3×4 layout, if its rotation part is one: finite, orthonormal to 1e-3
/// (f32's rounding is far below) and right-handed.
pub fn pose_from_fri(c: &[f32; 12]) -> Option<nalgebra::Isometry3<f64>> {
    if !c.iter().all(|v| v.is_finite()) {
        return None;
    }
    let e = |i: usize| c[i] as f64;
    let m = nalgebra::Matrix3::new(e(0), e(1), e(2), e(4), e(5), e(6), e(8), e(9), e(10));
    if (m.transpose() * m - nalgebra::Matrix3::identity()).norm() > 1e-3 || m.determinant() < 0.0 {
        return None;
    }
    let r = nalgebra::Rotation3::from_matrix(&m);
    Some(nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(e(3), e(7), e(11)),
        nalgebra::UnitQuaternion::from_rotation_matrix(&r),
    ))
}

/// Command flags: which fields of a command the KRC takes.
pub mod flags {
    /// Joint positions.
    pub const JOINT_POSITION: u32 = 0x0001;
    /// Additional joint torques.
    pub const JOINT_TORQUE: u32 = 0x0004;
    /// Joint stiffness.
    pub const JOINT_STIFFNESS: u32 = 0x0010;
    /// Joint damping (normalised).
    pub const JOINT_DAMPING: u32 = 0x0020;
    /// Cartesian pose.
    pub const CARTESIAN_POSE: u32 = 0x0100;
    /// Additional TCP wrench.
    pub const TCP_WRENCH: u32 = 0x0400;
    /// Cartesian stiffness.
    pub const CARTESIAN_STIFFNESS: u32 = 0x1000;
    /// Cartesian damping (normalised).
    pub const CARTESIAN_DAMPING: u32 = 0x2000;
}

/// The KRC's control strategy, as the measurement reports it (`robot.control`); set in KRL
/// before `friStart` and changed only in monitor mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize)]
pub enum Strategy {
    /// Joint impedance (control 3): τ = K_j (q_cmd − q) + D(d_j) + τ_add + g(q). The
    /// paper's law goes through it, with K_j = 0 and τ_add = Jᵀ F.
    #[default]
    JointImpedance,
    /// Cartesian impedance (control 2): τ = Jᵀ (K_c (x_cmd − x) + F_cmd) + D(d_c) + g(q),
    /// K_c diagonal in the commanded frame.
    CartesianImpedance,
}

impl Strategy {
    /// The measurement's `robot.control` value.
    pub fn wire(self) -> u16 {
        match self {
            Strategy::JointImpedance => 3,
            Strategy::CartesianImpedance => 2,
        }
    }
    /// From the measurement's `robot.control` value (position control and others: none).
    pub fn from_wire(v: u16) -> Option<Strategy> {
        match v {
            3 => Some(Strategy::JointImpedance),
            2 => Some(Strategy::CartesianImpedance),
            _ => None,
        }
    }
    /// The command flags the strategy needs.
    pub fn flags(self) -> u32 {
        match self {
            Strategy::JointImpedance => flags::JOINT_POSITION | flags::JOINT_TORQUE | flags::JOINT_STIFFNESS | flags::JOINT_DAMPING,
            Strategy::CartesianImpedance => {
                flags::CARTESIAN_POSE | flags::TCP_WRENCH | flags::CARTESIAN_STIFFNESS | flags::CARTESIAN_DAMPING
            }
        }
    }
}

/// The FRI state of the KRC.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum State {
    /// FRI off.
    #[default]
    Off,
    /// Monitor mode: the KRC sends measurements and reads commands, but does not act on them.
    Monitor,
    /// Command mode: the KRC acts on the commands.
    Command,
}

/// The link quality the KRC measures from the answers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Default, serde::Deserialize)]
pub enum Quality {
    /// Unacceptable.
    #[default]
    Unacceptable,
    /// Bad.
    Bad,
    /// OK.
    Ok,
    /// Perfect: the only quality in which the KRC enters command mode.
    Perfect,
}

/// The header every datagram starts with (8 bytes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Header {
    /// The sender's own counter.
    pub send_seq: u16,
    /// The counter of the last datagram received from the other side.
    pub reflected_seq: u16,
    /// The datagram's size in bytes.
    pub packet_size: u16,
    /// 0x2006 for a measurement, 0x1005 for a command.
    pub datagram_id: u16,
}

/// The data exchanged with the KRL program (132 bytes, at byte 8).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct KrlData {
    /// `$FRI_TO_REA[]` / `$FRI_FRM_REA[]`.
    pub real: [f32; 16],
    /// `$FRI_TO_INT[]` / `$FRI_FRM_INT[]`.
    pub int: [i32; 16],
    /// `$FRI_TO_BOOL[]` / `$FRI_FRM_BOOL[]`, one bit each.
    pub bool_bits: u16,
}

/// The interface's state (40 bytes, at byte 140 of a measurement).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Interface {
    /// The KRC's time, s.
    pub timestamp: f32,
    /// Off, monitor or command.
    pub state: State,
    /// The link quality.
    pub quality: Quality,
    /// The measurement cycle the KRC asks for, s.
    pub desired_msr_sample_time: f32,
    /// The command cycle, s.
    pub desired_cmd_sample_time: f32,
    /// Safety limits (KUKA's scaling factor).
    pub safety_limits: f32,
    /// Share of answers received.
    pub answer_rate: f32,
    /// Answer latency, s.
    pub latency: f32,
    /// Answer jitter, s.
    pub jitter: f32,
    /// Share of answers missed.
    pub miss_rate: f32,
    /// Answers missed so far.
    pub miss_counter: u32,
}

/// The robot's state (36 bytes, at byte 180 of a measurement).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct RobotStatus {
    /// Drive power, one bit a joint.
    pub power: u16,
    /// The active control strategy: 1 joint position, 2 Cartesian impedance, 3 joint impedance, 0 other.
    pub control: u16,
    /// Drive errors, one bit a joint.
    pub error: u16,
    /// Drive warnings, one bit a joint.
    pub warning: u16,
    /// Drive temperatures, °C.
    pub temperature: [f32; JOINTS],
}

/// A measurement datagram.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    /// Header.
    pub header: Header,
    /// KRL data.
    pub krl: KrlData,
    /// The interface.
    pub interface: Interface,
    /// The robot.
    pub robot: RobotStatus,
    /// Measured joint positions, rad (at 216).
    pub msr_jnt_pos: [f32; JOINTS],
    /// Measured Cartesian pose, 3×4 row-major (at 244).
    pub msr_cart_pos: [f32; 12],
    /// Commanded joint positions, rad (at 292).
    pub cmd_jnt_pos: [f32; JOINTS],
    /// Commanded joint position offsets (at 320).
    pub cmd_jnt_pos_offset: [f32; JOINTS],
    /// Commanded Cartesian pose (at 348).
    pub cmd_cart_pos: [f32; 12],
    /// Commanded Cartesian pose offset (at 396).
    pub cmd_cart_pos_offset: [f32; 12],
    /// Measured joint torques, N·m (at 444).
    pub msr_jnt_trq: [f32; JOINTS],
    /// Estimated external joint torques, N·m (at 472).
    pub est_ext_jnt_trq: [f32; JOINTS],
    /// Estimated external TCP wrench, [Fx Fy Fz Tz Ty Tx] (at 500).
    pub est_ext_tcp_ft: [f32; 6],
    /// The Jacobian, 6×7 row-major, rows X Y Z Rz Ry Rx (at 524).
    pub jacobian: [f32; 42],
    /// The mass matrix, 7×7 (at 692).
    pub mass_matrix: [f32; 49],
    /// Gravity torques, N·m (at 888).
    pub gravity: [f32; JOINTS],
}

impl Default for Measurement {
    fn default() -> Self {
        Measurement {
            header: Header { packet_size: MEASUREMENT_LEN as u16, datagram_id: MEASUREMENT_ID, ..Default::default() },
            krl: KrlData::default(),
            interface: Interface::default(),
            robot: RobotStatus::default(),
            msr_jnt_pos: [0.0; JOINTS],
            msr_cart_pos: [0.0; 12],
            cmd_jnt_pos: [0.0; JOINTS],
            cmd_jnt_pos_offset: [0.0; JOINTS],
            cmd_cart_pos: [0.0; 12],
            cmd_cart_pos_offset: [0.0; 12],
            msr_jnt_trq: [0.0; JOINTS],
            est_ext_jnt_trq: [0.0; JOINTS],
            est_ext_tcp_ft: [0.0; 6],
            jacobian: [0.0; 42],
            mass_matrix: [0.0; 49],
            gravity: [0.0; JOINTS],
        }
    }
}

/// A command datagram.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// Header.
    pub header: Header,
    /// KRL data.
    pub krl: KrlData,
    /// Which fields the KRC takes ([`flags`]) (at 140).
    pub cmd_flags: u32,
    /// Joint positions, rad (at 144).
    pub jnt_pos: [f32; JOINTS],
    /// Cartesian pose, 3×4 (at 172).
    pub cart_pos: [f32; 12],
    /// Additional joint torques, N·m (at 220).
    pub add_jnt_trq: [f32; JOINTS],
    /// Additional TCP wrench, [Fx Fy Fz Tz Ty Tx] (at 248).
    pub add_tcp_ft: [f32; 6],
    /// Joint stiffness, N·m/rad (at 272).
    pub jnt_stiffness: [f32; JOINTS],
    /// Joint damping, normalised (at 300).
    pub jnt_damping: [f32; JOINTS],
    /// Cartesian stiffness, [x y z Rz Ry Rx] (at 328).
    pub cart_stiffness: [f32; 6],
    /// Cartesian damping, normalised (at 352).
    pub cart_damping: [f32; 6],
}

impl Default for Command {
    fn default() -> Self {
        Command {
            header: Header { packet_size: COMMAND_LEN as u16, datagram_id: COMMAND_ID, ..Default::default() },
            krl: KrlData::default(),
            cmd_flags: 0,
            jnt_pos: [0.0; JOINTS],
            cart_pos: [0.0; 12],
            add_jnt_trq: [0.0; JOINTS],
            add_tcp_ft: [0.0; 6],
            jnt_stiffness: [0.0; JOINTS],
            jnt_damping: [0.0; JOINTS],
            cart_stiffness: [0.0; 6],
            cart_damping: [0.0; 6],
        }
    }
}

/// Why a datagram was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PacketError {
    /// Not the datagram's size.
    Length {
        /// What came.
        len: usize,
        /// What the datagram is.
        expected: usize,
    },
    /// The header's id is another datagram's.
    Id {
        /// What the header says.
        found: u16,
        /// What it should say.
        expected: u16,
    },
    /// The header's size field disagrees with the datagram's size.
    SizeField {
        /// What the header says.
        found: u16,
        /// The datagram's size.
        expected: u16,
    },
    /// A state or quality out of its range.
    Enum {
        /// The field.
        field: &'static str,
        /// Its value.
        value: u16,
    },
}

impl std::fmt::Display for PacketError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PacketError::Length { len, expected } => write!(f, "an FRI datagram of {len} bytes: expected {expected}"),
            PacketError::Id { found, expected } => write!(f, "FRI datagram id {found:#06x}: expected {expected:#06x}"),
            PacketError::SizeField { found, expected } => write!(f, "FRI header says {found} bytes: the datagram has {expected}"),
            PacketError::Enum { field, value } => write!(f, "FRI {field} {value}: out of its range"),
        }
    }
}

impl std::error::Error for PacketError {}

/// Reads little-endian fields in order from a buffer of known length.
struct Reader<'a> {
    b: &'a [u8],
    pos: usize,
}

impl Reader<'_> {
    fn u16(&mut self) -> u16 {
        let v = u16::from_le_bytes([self.b[self.pos], self.b[self.pos + 1]]);
        self.pos += 2;
        v
    }
    fn u32(&mut self) -> u32 {
        let p = self.pos;
        self.pos += 4;
        u32::from_le_bytes([self.b[p], self.b[p + 1], self.b[p + 2], self.b[p + 3]])
    }
    fn f32(&mut self) -> f32 {
        f32::from_bits(self.u32())
    }
    /// N words: one bounds check for the whole array, then whole 4-byte chunks.
    fn words<const N: usize>(&mut self) -> [u32; N] {
        let s = &self.b[self.pos..self.pos + 4 * N];
        self.pos += 4 * N;
        let mut a = [0u32; N];
        for (v, c) in a.iter_mut().zip(s.chunks_exact(4)) {
            *v = u32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        }
        a
    }
    /// N floats, as `words` (the map from words was 20 % slower: measured).
    fn f32s<const N: usize>(&mut self) -> [f32; N] {
        let s = &self.b[self.pos..self.pos + 4 * N];
        self.pos += 4 * N;
        let mut a = [0.0; N];
        for (v, c) in a.iter_mut().zip(s.chunks_exact(4)) {
            *v = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        }
        a
    }
    fn header(&mut self) -> Header {
        Header { send_seq: self.u16(), reflected_seq: self.u16(), packet_size: self.u16(), datagram_id: self.u16() }
    }
    fn krl(&mut self) -> KrlData {
        let real = self.f32s();
        let int = self.words::<16>().map(|v| v as i32);
        let bool_bits = self.u16();
        self.pos += 2; // fill
        KrlData { real, int, bool_bits }
    }
}

/// Writes little-endian fields in order into a buffer of known length.
struct Writer<'a> {
    b: &'a mut [u8],
    pos: usize,
}

impl Writer<'_> {
    fn u16(&mut self, v: u16) {
        self.b[self.pos..self.pos + 2].copy_from_slice(&v.to_le_bytes());
        self.pos += 2;
    }
    fn u32(&mut self, v: u32) {
        self.b[self.pos..self.pos + 4].copy_from_slice(&v.to_le_bytes());
        self.pos += 4;
    }
    fn f32s(&mut self, v: &[f32]) {
        for x in v {
            self.u32(x.to_bits());
        }
    }
    fn header(&mut self, h: &Header) {
        self.u16(h.send_seq);
        self.u16(h.reflected_seq);
        self.u16(h.packet_size);
        self.u16(h.datagram_id);
    }
    fn krl(&mut self, k: &KrlData) {
        self.f32s(&k.real);
        for v in k.int {
            self.u32(v as u32);
        }
        self.u16(k.bool_bits);
        self.u16(0);
    }
}

fn check_header(b: &[u8], len: usize, id: u16) -> Result<(), PacketError> {
    if b.len() != len {
        return Err(PacketError::Length { len: b.len(), expected: len });
    }
    let found_id = u16::from_le_bytes([b[6], b[7]]);
    if found_id != id {
        return Err(PacketError::Id { found: found_id, expected: id });
    }
    let size = u16::from_le_bytes([b[4], b[5]]);
    if size as usize != len {
        return Err(PacketError::SizeField { found: size, expected: len as u16 });
    }
    Ok(())
}

impl Measurement {
    /// Decodes a measurement: exactly 916 bytes, id 0x2006, its size field 916, state and
    /// quality in range. The floats are as sent (a NaN included): the sink checks what it uses.
    pub fn decode(b: &[u8]) -> Result<Measurement, PacketError> {
        check_header(b, MEASUREMENT_LEN, MEASUREMENT_ID)?;
        let mut r = Reader { b, pos: 0 };
        let header = r.header();
        let krl = r.krl();
        let timestamp = r.f32();
        let state = match r.u16() {
            0 => State::Off,
            1 => State::Monitor,
            2 => State::Command,
            v => return Err(PacketError::Enum { field: "state", value: v }),
        };
        let quality = match r.u16() {
            0 => Quality::Unacceptable,
            1 => Quality::Bad,
            2 => Quality::Ok,
            3 => Quality::Perfect,
            v => return Err(PacketError::Enum { field: "quality", value: v }),
        };
        let interface = Interface {
            timestamp,
            state,
            quality,
            desired_msr_sample_time: r.f32(),
            desired_cmd_sample_time: r.f32(),
            safety_limits: r.f32(),
            answer_rate: r.f32(),
            latency: r.f32(),
            jitter: r.f32(),
            miss_rate: r.f32(),
            miss_counter: r.u32(),
        };
        let robot = RobotStatus { power: r.u16(), control: r.u16(), error: r.u16(), warning: r.u16(), temperature: r.f32s() };
        debug_assert_eq!(r.pos, 216);
        Ok(Measurement {
            header,
            krl,
            interface,
            robot,
            msr_jnt_pos: r.f32s(),
            msr_cart_pos: r.f32s(),
            cmd_jnt_pos: r.f32s(),
            cmd_jnt_pos_offset: r.f32s(),
            cmd_cart_pos: r.f32s(),
            cmd_cart_pos_offset: r.f32s(),
            msr_jnt_trq: r.f32s(),
            est_ext_jnt_trq: r.f32s(),
            est_ext_tcp_ft: r.f32s(),
            jacobian: r.f32s(),
            mass_matrix: r.f32s(),
            gravity: r.f32s(),
        })
    }

    /// Encodes into a datagram's bytes (the KRC simulator's side); the header's size and
    /// id are written as the datagram's.
    pub fn encode(&self, b: &mut [u8; MEASUREMENT_LEN]) {
        let mut w = Writer { b, pos: 0 };
        w.header(&Header { packet_size: MEASUREMENT_LEN as u16, datagram_id: MEASUREMENT_ID, ..self.header });
        w.krl(&self.krl);
        let i = &self.interface;
        w.f32s(&[i.timestamp]);
        w.u16(i.state as u16);
        w.u16(i.quality as u16);
        w.f32s(&[i.desired_msr_sample_time, i.desired_cmd_sample_time, i.safety_limits, i.answer_rate, i.latency, i.jitter, i.miss_rate]);
        w.u32(i.miss_counter);
        let s = &self.robot;
        w.u16(s.power);
        w.u16(s.control);
        w.u16(s.error);
        w.u16(s.warning);
        w.f32s(&s.temperature);
        for a in [
            &self.msr_jnt_pos[..],
            &self.msr_cart_pos,
            &self.cmd_jnt_pos,
            &self.cmd_jnt_pos_offset,
            &self.cmd_cart_pos,
            &self.cmd_cart_pos_offset,
        ] {
            w.f32s(a);
        }
        for a in [&self.msr_jnt_trq[..], &self.est_ext_jnt_trq, &self.est_ext_tcp_ft, &self.jacobian, &self.mass_matrix, &self.gravity] {
            w.f32s(a);
        }
        debug_assert_eq!(w.pos, MEASUREMENT_LEN);
    }
}

impl Command {
    /// The KRC's hold, whatever its strategy: the joint spring (the KRC's hold stiffness,
    /// damping 0.7) about `joints` and the Cartesian spring (`cart_stiffness`, FRI's order)
    /// about `pose`, nothing added; with no joints or pose known, that spring at zero.
    pub fn hold(&mut self, strategy: Strategy, joints: Option<[f32; JOINTS]>, pose: Option<[f32; 12]>, cart_stiffness: [f32; 6]) {
        self.cmd_flags = strategy.flags();
        self.add_jnt_trq = [0.0; JOINTS];
        self.add_tcp_ft = [0.0; 6];
        match joints {
            Some(q) => {
                self.jnt_pos = q;
                self.jnt_stiffness = [HOLD_STIFFNESS; JOINTS];
                self.jnt_damping = [0.7; JOINTS];
            }
            None => {
                self.jnt_pos = [0.0; JOINTS];
                self.jnt_stiffness = [0.0; JOINTS];
                self.jnt_damping = [0.0; JOINTS];
            }
        }
        match pose {
            Some(c) => {
                self.cart_pos = c;
                self.cart_stiffness = cart_stiffness;
                self.cart_damping = [0.7; 6];
            }
            None => {
                self.cart_pos = pose_to_fri(&nalgebra::Isometry3::identity());
                self.cart_stiffness = [0.0; 6];
                self.cart_damping = [0.0; 6];
            }
        }
    }

    /// Decodes a command (the KRC simulator's side): exactly 376 bytes, id 0x1005, its
    /// size field 376.
    pub fn decode(b: &[u8]) -> Result<Command, PacketError> {
        check_header(b, COMMAND_LEN, COMMAND_ID)?;
        let mut r = Reader { b, pos: 0 };
        let c = Command {
            header: r.header(),
            krl: r.krl(),
            cmd_flags: r.u32(),
            jnt_pos: r.f32s(),
            cart_pos: r.f32s(),
            add_jnt_trq: r.f32s(),
            add_tcp_ft: r.f32s(),
            jnt_stiffness: r.f32s(),
            jnt_damping: r.f32s(),
            cart_stiffness: r.f32s(),
            cart_damping: r.f32s(),
        };
        debug_assert_eq!(r.pos, COMMAND_LEN);
        Ok(c)
    }

    /// Encodes into a datagram's bytes; the header's size and id are written as the
    /// datagram's.
    pub fn encode(&self, b: &mut [u8; COMMAND_LEN]) {
        let mut w = Writer { b, pos: 0 };
        w.header(&Header { packet_size: COMMAND_LEN as u16, datagram_id: COMMAND_ID, ..self.header });
        w.krl(&self.krl);
        w.u32(self.cmd_flags);
        for a in [
            &self.jnt_pos[..],
            &self.cart_pos,
            &self.add_jnt_trq,
            &self.add_tcp_ft,
            &self.jnt_stiffness,
            &self.jnt_damping,
            &self.cart_stiffness,
            &self.cart_damping,
        ] {
            w.f32s(a);
        }
        debug_assert_eq!(w.pos, COMMAND_LEN);
    }

    /// The answer to `m`, as the protocol has it: this side's counter + 1 as its send
    /// sequence, the measurement's send sequence reflected.
    pub fn answering(&mut self, m: &Measurement, counter: &mut u16) {
        *counter = counter.wrapping_add(1);
        self.header.send_seq = *counter;
        self.header.reflected_seq = m.header.send_seq;
    }

    /// True when every float of the command is finite (what the sink checks before each
    /// datagram it sends).
    pub fn all_finite(&self) -> bool {
        [
            &self.jnt_pos[..],
            &self.cart_pos,
            &self.add_jnt_trq,
            &self.add_tcp_ft,
            &self.jnt_stiffness,
            &self.jnt_damping,
            &self.cart_stiffness,
            &self.cart_damping,
        ]
        .iter()
        .all(|a| a.iter().all(|v| v.is_finite()))
            && self.krl.real.iter().all(|v| v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(b: &[u8], off: usize) -> f32 {
        f32::from_le_bytes([b[off], b[off + 1], b[off + 2], b[off + 3]])
    }

    #[test]
    fn every_field_of_a_measurement_is_at_its_documented_offset() {
        let mut m = Measurement::default();
        m.header.send_seq = 0x0102;
        m.header.reflected_seq = 0x0304;
        m.krl.real[0] = 1.5;
        m.krl.int[15] = -7;
        m.krl.bool_bits = 0x8001;
        m.interface = Interface {
            timestamp: 12.5,
            state: State::Command,
            quality: Quality::Perfect,
            desired_msr_sample_time: 0.001,
            miss_counter: 9,
            ..Default::default()
        };
        m.robot.control = 3;
        m.robot.temperature[6] = 41.0;
        m.msr_jnt_pos[0] = 0.25;
        m.msr_cart_pos[11] = 0.9;
        m.cmd_jnt_pos[0] = -0.5;
        m.cmd_jnt_pos_offset[0] = 0.125;
        m.cmd_cart_pos[0] = 1.0;
        m.cmd_cart_pos_offset[0] = 2.0;
        m.msr_jnt_trq[0] = 3.0;
        m.est_ext_jnt_trq[0] = 4.0;
        m.est_ext_tcp_ft[3] = 5.0;
        m.jacobian[41] = 6.0;
        m.mass_matrix[0] = 7.0;
        m.gravity[6] = 8.0;
        let mut b = [0u8; MEASUREMENT_LEN];
        m.encode(&mut b);
        assert_eq!(&b[0..8], &[0x02, 0x01, 0x04, 0x03, 0x94, 0x03, 0x06, 0x20]);
        assert_eq!(at(&b, 8), 1.5);
        assert_eq!(i32::from_le_bytes([b[132], b[133], b[134], b[135]]), -7);
        assert_eq!(u16::from_le_bytes([b[136], b[137]]), 0x8001);
        assert_eq!(at(&b, 140), 12.5);
        assert_eq!(u16::from_le_bytes([b[144], b[145]]), 2);
        assert_eq!(u16::from_le_bytes([b[146], b[147]]), 3);
        assert_eq!(at(&b, 148), 0.001);
        assert_eq!(u32::from_le_bytes([b[176], b[177], b[178], b[179]]), 9);
        assert_eq!(u16::from_le_bytes([b[182], b[183]]), 3);
        assert_eq!(at(&b, 188 + 24), 41.0);
        for (off, v) in [
            (216, 0.25),
            (244 + 44, 0.9),
            (292, -0.5),
            (320, 0.125),
            (348, 1.0),
            (396, 2.0),
            (444, 3.0),
            (472, 4.0),
            (500 + 12, 5.0),
            (524 + 164, 6.0),
            (692, 7.0),
            (888 + 24, 8.0),
        ] {
            assert_eq!(at(&b, off), v, "at {off}");
        }
        assert_eq!(Measurement::decode(&b), Ok(m));
    }

    #[test]
    fn every_field_of_a_command_is_at_its_documented_offset() {
        let mut c = Command {
            cmd_flags: flags::JOINT_POSITION | flags::JOINT_TORQUE | flags::JOINT_STIFFNESS | flags::JOINT_DAMPING,
            ..Default::default()
        };
        c.jnt_pos[0] = 0.5;
        c.cart_pos[11] = 0.7;
        c.add_jnt_trq[6] = -1.5;
        c.add_tcp_ft[0] = 2.5;
        c.jnt_stiffness[0] = 0.0;
        c.jnt_damping[6] = 0.7;
        c.cart_stiffness[5] = 300.0;
        c.cart_damping[5] = 0.7;
        let m = Measurement { header: Header { send_seq: 41, ..Default::default() }, ..Default::default() };
        let mut counter = 9;
        c.answering(&m, &mut counter);
        let mut b = [0u8; COMMAND_LEN];
        c.encode(&mut b);
        assert_eq!(&b[0..8], &[10, 0, 41, 0, 0x78, 0x01, 0x05, 0x10]);
        assert_eq!(u32::from_le_bytes([b[140], b[141], b[142], b[143]]), 0x35);
        for (off, v) in [(144, 0.5), (172 + 44, 0.7), (220 + 24, -1.5), (248, 2.5), (300 + 24, 0.7), (328 + 20, 300.0), (352 + 20, 0.7)] {
            assert_eq!(at(&b, off), v, "at {off}");
        }
        assert_eq!(Command::decode(&b), Ok(c));
        assert!(c.all_finite());
        c.add_jnt_trq[0] = f32::NAN;
        assert!(!c.all_finite());
    }

    #[test]
    fn datagrams_of_another_size_id_or_state_are_refused_with_what_was_expected() {
        let mut b = [0u8; MEASUREMENT_LEN];
        Measurement::default().encode(&mut b);
        assert_eq!(Measurement::decode(&b[..915]), Err(PacketError::Length { len: 915, expected: 916 }));
        assert_eq!(Measurement::decode(&[]), Err(PacketError::Length { len: 0, expected: 916 }));
        let mut c = [0u8; COMMAND_LEN];
        Command::default().encode(&mut c);
        assert_eq!(Measurement::decode(&c), Err(PacketError::Length { len: 376, expected: 916 }));
        let mut wrong = b;
        wrong[6..8].copy_from_slice(&COMMAND_ID.to_le_bytes());
        assert_eq!(Measurement::decode(&wrong), Err(PacketError::Id { found: 0x1005, expected: 0x2006 }));
        let mut wrong = b;
        wrong[4..6].copy_from_slice(&900u16.to_le_bytes());
        assert_eq!(Measurement::decode(&wrong), Err(PacketError::SizeField { found: 900, expected: 916 }));
        let mut wrong = b;
        wrong[144..146].copy_from_slice(&7u16.to_le_bytes());
        assert_eq!(Measurement::decode(&wrong), Err(PacketError::Enum { field: "state", value: 7 }));
        let mut wrong = b;
        wrong[146..148].copy_from_slice(&4u16.to_le_bytes());
        assert!(Measurement::decode(&wrong).unwrap_err().to_string().contains("quality 4"));
        assert!(Command::decode(&b).is_err());
    }
}
