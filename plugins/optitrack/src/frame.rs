//! A frame of data (message 7) walked in place: the rigid bodies and the timing, with
//! nothing allocated, whatever the bytes. This is what the source runs on every frame;
//! the `natnet` crate's decoder (which builds every section into vectors and strings)
//! serves the tools, the server information and the model definitions.
//!
//! Layout (`../shared/PROTOCOLS.md`, NatNet SDK 4.1's `PacketClient.cpp`): frame number;
//! marker sets; legacy markers; rigid bodies (38 bytes each from 3.0); skeletons; assets
//! (4.1); labelled markers (26 bytes from 3.0); force plates; devices; the suffix. From 4.1
//! every section's count is followed by its size in bytes. Sections other than the rigid
//! bodies are checked for their bounds and skipped.

use natnet::Version;

/// Bytes of one rigid body from NatNet 3.0 on: id, position, orientation, mean marker
/// error, parameters.
pub const RIGID_BODY_BYTES: usize = 38;
const LABELED_MARKER_BYTES: usize = 26;

/// The frame layouts this walker knows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// NatNet 3.0, 3.1 and 4.0: counts only.
    Counted,
    /// NatNet 4.1: counts and section sizes, assets, the precision timestamp.
    Sized,
}

impl Layout {
    /// The layout of a NatNet version; `None` outside 3.0 to 4.1.
    pub fn of(v: Version) -> Option<Layout> {
        match (v.major, v.minor) {
            (3, 0 | 1) | (4, 0) => Some(Layout::Counted),
            (4, 1) => Some(Layout::Sized),
            _ => None,
        }
    }
}

/// One rigid body of a frame, in the server's units and axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    /// The streaming id (named by the model definitions).
    pub id: i32,
    /// Position, m (Motive's frame: Y up).
    pub position: [f32; 3],
    /// Orientation quaternion qx qy qz qw.
    pub orientation: [f32; 4],
    /// Mean marker error, m.
    pub mean_error: f32,
    /// Parameter bits; 0x01 is tracking valid.
    pub params: u16,
}

impl Body {
    /// Motive tracked the body in this frame.
    pub fn tracking_valid(&self) -> bool {
        self.params & 0x01 != 0
    }
    fn read(b: &[u8]) -> Body {
        let f = |i: usize| f32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        Body {
            id: i32::from_le_bytes([b[0], b[1], b[2], b[3]]),
            position: [f(4), f(8), f(12)],
            orientation: [f(16), f(20), f(24), f(28)],
            mean_error: f(32),
            params: u16::from_le_bytes([b[36], b[37]]),
        }
    }
}

/// The frame's suffix: when it was taken and sent.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Timing {
    /// Motive's software timestamp, s.
    pub timestamp: f64,
    /// Cameras' mid-exposure, in ticks of the server's high-resolution clock.
    pub mid_exposure: u64,
    /// When the data reached Motive, ticks.
    pub data_received: u64,
    /// When Motive sent the frame, ticks.
    pub transmit: u64,
}

impl Timing {
    /// The latency Motive reports, from mid-exposure to transmission (s), for a clock of
    /// `ticks_per_s`; 0 when the ticks do not give one (a clock of 0, ticks out of order).
    pub fn latency_s(&self, ticks_per_s: u64) -> f64 {
        if ticks_per_s == 0 || self.transmit < self.mid_exposure {
            return 0.0;
        }
        let l = (self.transmit - self.mid_exposure) as f64 / ticks_per_s as f64;
        // beyond a second it is no latency but a clock that was reset
        if l < 1.0 {
            l
        } else {
            0.0
        }
    }
}

/// A frame of data, borrowed from its datagram.
#[derive(Clone, Copy, Debug)]
pub struct FrameView<'a> {
    /// Motive's frame number.
    pub frame_number: i32,
    bodies: &'a [u8],
    /// The suffix's times.
    pub timing: Timing,
    /// The frame's parameter bits: 0x01 recording, 0x02 the model list changed.
    pub params: u16,
}

impl<'a> FrameView<'a> {
    /// The rigid bodies, decoded as they are iterated.
    pub fn bodies(&self) -> impl ExactSizeIterator<Item = Body> + 'a {
        self.bodies.chunks_exact(RIGID_BODY_BYTES).map(Body::read)
    }
    /// Motive's model list changed since the previous frame: ask for the definitions.
    pub fn models_changed(&self) -> bool {
        self.params & 0x02 != 0
    }
}

/// Why a datagram is not a frame, and where.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameError {
    /// Shorter than a message header.
    NoHeader {
        /// The datagram's length.
        len: usize,
    },
    /// Another message than a frame of data.
    NotAFrame {
        /// Its message id.
        id: u16,
    },
    /// The bytes ended inside a field.
    Truncated {
        /// The offset in the payload where the field began.
        offset: usize,
        /// What was being read.
        field: &'static str,
    },
    /// A count below zero, or larger than the bytes left could hold.
    Count {
        /// Where the count is.
        offset: usize,
        /// Its value.
        count: i64,
        /// The section.
        field: &'static str,
    },
    /// A 4.1 section whose size does not match its entries.
    SectionSize {
        /// Where the size is.
        offset: usize,
        /// The section.
        field: &'static str,
    },
    /// A marker set's name without its terminating NUL.
    Unterminated {
        /// Where the name began.
        offset: usize,
    },
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FrameError::NoHeader { len } => write!(f, "a datagram of {len} bytes: expected a 4-byte NatNet header"),
            FrameError::NotAFrame { id } => write!(f, "message {id}: expected a frame of data (7)"),
            FrameError::Truncated { offset, field } => write!(f, "the frame ends inside {field} at byte {offset} of its payload"),
            FrameError::Count { offset, count, field } => {
                write!(f, "{field}: count {count} at byte {offset} of the payload is below 0 or more than the bytes left hold")
            }
            FrameError::SectionSize { offset, field } => write!(f, "{field}: the section size at byte {offset} does not match its entries"),
            FrameError::Unterminated { offset } => write!(f, "a marker set name at byte {offset} has no terminating NUL"),
        }
    }
}

impl std::error::Error for FrameError {}

struct Reader<'a> {
    b: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], FrameError> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.b.len()).ok_or(FrameError::Truncated { offset: self.pos, field })?;
        let s = &self.b[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn u16(&mut self, field: &'static str) -> Result<u16, FrameError> {
        let s = self.take(2, field)?;
        Ok(u16::from_le_bytes([s[0], s[1]]))
    }
    fn i32(&mut self, field: &'static str) -> Result<i32, FrameError> {
        let s = self.take(4, field)?;
        Ok(i32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    fn u64(&mut self, field: &'static str) -> Result<u64, FrameError> {
        let s = self.take(8, field)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(s);
        Ok(u64::from_le_bytes(a))
    }
    fn left(&self) -> usize {
        self.b.len() - self.pos
    }
    /// A count of entries of at least `min` bytes each, checked against the bytes left.
    fn count(&mut self, min: usize, field: &'static str) -> Result<usize, FrameError> {
        let offset = self.pos;
        let c = self.i32(field)?;
        match usize::try_from(c) {
            Ok(n) if n.checked_mul(min).is_some_and(|b| b <= self.left()) => Ok(n),
            _ => Err(FrameError::Count { offset, count: i64::from(c), field }),
        }
    }
    /// `n` entries of `size` bytes.
    fn entries(&mut self, n: usize, size: usize, field: &'static str) -> Result<&'a [u8], FrameError> {
        let len = n.checked_mul(size).ok_or(FrameError::Truncated { offset: self.pos, field })?;
        self.take(len, field)
    }
    /// A 4.1 section's size; the section's bytes follow.
    fn size(&mut self, field: &'static str) -> Result<(usize, usize), FrameError> {
        let offset = self.pos;
        let s = self.i32(field)?;
        match usize::try_from(s) {
            Ok(n) if n <= self.left() => Ok((offset, n)),
            _ => Err(FrameError::SectionSize { offset, field }),
        }
    }
    fn cstr(&mut self) -> Result<(), FrameError> {
        let offset = self.pos;
        let n = self.b[self.pos..].iter().position(|&c| c == 0).ok_or(FrameError::Unterminated { offset })?;
        self.pos += n + 1;
        Ok(())
    }
}

/// Walks one datagram (header included) as a frame of `layout`.
pub fn parse_frame(datagram: &[u8], layout: Layout) -> Result<FrameView<'_>, FrameError> {
    if datagram.len() < 4 {
        return Err(FrameError::NoHeader { len: datagram.len() });
    }
    let id = u16::from_le_bytes([datagram[0], datagram[1]]);
    if id != natnet::NAT_FRAMEOFDATA {
        return Err(FrameError::NotAFrame { id });
    }
    // the header's payload size is not trusted (the bytes are): the datagram bounds it
    parse_payload(&datagram[4..], layout)
}

/// Walks a frame's payload (after the 4-byte header).
pub fn parse_payload(payload: &[u8], layout: Layout) -> Result<FrameView<'_>, FrameError> {
    let mut r = Reader { b: payload, pos: 0 };
    let frame_number = r.i32("the frame number")?;
    let sized = layout == Layout::Sized;
    // skips a 4.1 section whole, after its count
    let skip_sized = |r: &mut Reader<'_>, field: &'static str| -> Result<(), FrameError> {
        let offset = r.pos;
        let c = r.i32(field)?;
        if c < 0 {
            return Err(FrameError::Count { offset, count: i64::from(c), field });
        }
        let (_, n) = r.size(field)?;
        r.take(n, field).map(drop)
    };
    // marker sets
    if sized {
        skip_sized(&mut r, "marker sets")?;
    } else {
        let n = r.count(5, "marker sets")?;
        for _ in 0..n {
            r.cstr()?;
            let m = r.count(12, "a marker set's markers")?;
            r.entries(m, 12, "a marker set's markers")?;
        }
    }
    // legacy unlabelled markers
    if sized {
        skip_sized(&mut r, "legacy markers")?;
    } else {
        let n = r.count(12, "legacy markers")?;
        r.entries(n, 12, "legacy markers")?;
    }
    // rigid bodies
    let n = r.count(RIGID_BODY_BYTES, "rigid bodies")?;
    if sized {
        let (offset, size) = r.size("rigid bodies")?;
        if size != n * RIGID_BODY_BYTES {
            return Err(FrameError::SectionSize { offset, field: "rigid bodies" });
        }
    }
    let bodies = r.entries(n, RIGID_BODY_BYTES, "rigid bodies")?;
    // skeletons: id, bodies, bodies × 38
    if sized {
        skip_sized(&mut r, "skeletons")?;
    } else {
        let n = r.count(8, "skeletons")?;
        for _ in 0..n {
            r.i32("a skeleton's id")?;
            let b = r.count(RIGID_BODY_BYTES, "a skeleton's bodies")?;
            r.entries(b, RIGID_BODY_BYTES, "a skeleton's bodies")?;
        }
    }
    if sized {
        skip_sized(&mut r, "assets")?;
        skip_sized(&mut r, "labelled markers")?;
        skip_sized(&mut r, "force plates")?;
        skip_sized(&mut r, "devices")?;
    } else {
        let n = r.count(LABELED_MARKER_BYTES, "labelled markers")?;
        r.entries(n, LABELED_MARKER_BYTES, "labelled markers")?;
        for field in ["force plates", "devices"] {
            let n = r.count(8, field)?;
            for _ in 0..n {
                r.i32(field)?;
                let channels = r.count(4, field)?;
                for _ in 0..channels {
                    let frames = r.count(4, field)?;
                    r.entries(frames, 4, field)?;
                }
            }
        }
    }
    // the suffix
    r.take(8, "the timecode")?;
    let timestamp = f64::from_bits(r.u64("the timestamp")?);
    let mid_exposure = r.u64("the mid-exposure time")?;
    let data_received = r.u64("the data-received time")?;
    let transmit = r.u64("the transmit time")?;
    if sized {
        r.take(8, "the precision timestamp")?;
    }
    let params = r.u16("the frame's parameters")?;
    // the end-of-data word (0); bytes after it are ignored, as Motive's own clients do
    r.i32("the end of data")?;
    Ok(FrameView { frame_number, bodies, timing: Timing { timestamp, mid_exposure, data_received, transmit }, params })
}
