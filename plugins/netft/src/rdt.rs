//! The RDT wire format of the ATI Net F/T (`../shared/PROTOCOLS.md`, from ATI's Net F/T
//! manual 9620-05-NET FT): requests of 8 bytes to the sensor's UDP port 49152, records of
//! 36 bytes back, all big-endian. Every decoder takes untrusted bytes: lengths are checked
//! before any read, nothing is allocated, nothing panics.

/// The sensor's RDT port.
pub const RDT_PORT: u16 = 49152;
/// The header every request starts with.
pub const REQUEST_HEADER: u16 = 0x1234;
/// Bytes of one request.
pub const REQUEST_LEN: usize = 8;
/// Bytes of one record.
pub const RECORD_LEN: usize = 36;
/// Records in one datagram at most: the Net F/T's RDT buffer holds up to 40 records in
/// buffered mode; a longer datagram is not from a sensor and is refused whole.
pub const MAX_RECORDS: usize = 40;
/// The status word's error summary bit.
pub const STATUS_ERROR: u32 = 0x8000_0000;

/// A request's command word.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Command {
    /// 0x0000: stop streaming.
    Stop,
    /// 0x0002: stream one record a datagram, as fast as the sensor samples.
    StartRealTime,
    /// 0x0003: stream records in batches of the sensor's RDT buffer size.
    StartBuffered,
    /// 0x0041: reset the status word's latched bits.
    ResetThresholdLatch,
    /// 0x0042: take the present reading as the software bias (tare).
    SetSoftwareBias,
}

impl Command {
    /// The command's wire value.
    pub fn code(self) -> u16 {
        match self {
            Command::Stop => 0x0000,
            Command::StartRealTime => 0x0002,
            Command::StartBuffered => 0x0003,
            Command::ResetThresholdLatch => 0x0041,
            Command::SetSoftwareBias => 0x0042,
        }
    }
    /// The command of a wire value, if it is one.
    pub fn from_code(code: u16) -> Option<Command> {
        Some(match code {
            0x0000 => Command::Stop,
            0x0002 => Command::StartRealTime,
            0x0003 => Command::StartBuffered,
            0x0041 => Command::ResetThresholdLatch,
            0x0042 => Command::SetSoftwareBias,
            _ => return None,
        })
    }
}

/// A request to the sensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Request {
    /// What to do.
    pub command: Command,
    /// Records to send before stopping by itself; 0 streams until told to stop.
    pub sample_count: u32,
}

impl Request {
    /// The 8 bytes on the wire.
    pub fn encode(&self) -> [u8; REQUEST_LEN] {
        let mut b = [0u8; REQUEST_LEN];
        b[0..2].copy_from_slice(&REQUEST_HEADER.to_be_bytes());
        b[2..4].copy_from_slice(&self.command.code().to_be_bytes());
        b[4..8].copy_from_slice(&self.sample_count.to_be_bytes());
        b
    }
    /// A request from a datagram (what the simulator reads).
    pub fn decode(datagram: &[u8]) -> Result<Request, RdtError> {
        let b: &[u8; REQUEST_LEN] = datagram.try_into().map_err(|_| RdtError::RequestLength { len: datagram.len() })?;
        let header = u16::from_be_bytes([b[0], b[1]]);
        if header != REQUEST_HEADER {
            return Err(RdtError::RequestHeader { found: header });
        }
        let code = u16::from_be_bytes([b[2], b[3]]);
        let command = Command::from_code(code).ok_or(RdtError::UnknownCommand { code })?;
        Ok(Request { command, sample_count: u32::from_be_bytes([b[4], b[5], b[6], b[7]]) })
    }
}

/// One RDT record: the sensor's reading in counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Record {
    /// Counts the datagrams the sensor sent since streaming started (a gap is a loss).
    pub rdt_sequence: u32,
    /// Counts the sensor's internal samples (7 kHz), whether sent or not.
    pub ft_sequence: u32,
    /// The status word: 0 when healthy; bit 31 summarises an error.
    pub status: u32,
    /// Fx Fy Fz Tx Ty Tz in counts.
    pub counts: [i32; 6],
}

impl Record {
    /// The 36 bytes on the wire.
    pub fn encode(&self) -> [u8; RECORD_LEN] {
        let mut b = [0u8; RECORD_LEN];
        b[0..4].copy_from_slice(&self.rdt_sequence.to_be_bytes());
        b[4..8].copy_from_slice(&self.ft_sequence.to_be_bytes());
        b[8..12].copy_from_slice(&self.status.to_be_bytes());
        for (i, c) in self.counts.iter().enumerate() {
            b[12 + 4 * i..16 + 4 * i].copy_from_slice(&c.to_be_bytes());
        }
        b
    }
    /// One record from exactly 36 bytes.
    pub fn decode(b: &[u8; RECORD_LEN]) -> Record {
        let w = |i: usize| [b[i], b[i + 1], b[i + 2], b[i + 3]];
        let mut counts = [0i32; 6];
        for (k, c) in counts.iter_mut().enumerate() {
            *c = i32::from_be_bytes(w(12 + 4 * k));
        }
        Record { rdt_sequence: u32::from_be_bytes(w(0)), ft_sequence: u32::from_be_bytes(w(4)), status: u32::from_be_bytes(w(8)), counts }
    }
    /// Force (N) and torque (N·m) from the counts: counts / counts-per-unit.
    pub fn scaled(&self, scale: &CountsPerUnit) -> [f64; 6] {
        let mut v = [0.0; 6];
        for (i, x) in v.iter_mut().enumerate() {
            *x = self.counts[i] as f64 / if i < 3 { scale.force } else { scale.torque };
        }
        v
    }
}

/// The sensor's scaling: counts per newton and per newton-metre (netftapi2.xml's `cfgcpf`
/// and `cfgcpt`; commonly 1,000,000).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CountsPerUnit {
    /// Counts per N.
    pub force: f64,
    /// Counts per N·m.
    pub torque: f64,
}

impl CountsPerUnit {
    /// Checked: both finite and positive.
    pub fn new(force: f64, torque: f64) -> Result<CountsPerUnit, String> {
        if !(force > 0.0 && force.is_finite() && torque > 0.0 && torque.is_finite()) {
            return Err(format!("counts per force and per torque must be finite and > 0 (got {force} and {torque})"));
        }
        Ok(CountsPerUnit { force, torque })
    }
}

/// The records of one datagram: 1 to [`MAX_RECORDS`] whole records, nothing else. Checks
/// the length only; the records are decoded as they are iterated.
pub fn records(datagram: &[u8]) -> Result<impl ExactSizeIterator<Item = Record> + '_, RdtError> {
    let len = datagram.len();
    if len < RECORD_LEN {
        return Err(RdtError::Truncated { len });
    }
    if len > RECORD_LEN * MAX_RECORDS {
        return Err(RdtError::Oversized { len, max: RECORD_LEN * MAX_RECORDS });
    }
    if !len.is_multiple_of(RECORD_LEN) {
        return Err(RdtError::PartialRecord { len });
    }
    Ok(datagram.chunks_exact(RECORD_LEN).map(|c| Record::decode(c.try_into().unwrap_or(&[0; RECORD_LEN]))))
}

/// Why a datagram was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RdtError {
    /// Shorter than one record.
    Truncated {
        /// Its length.
        len: usize,
    },
    /// Longer than the sensor's largest batch.
    Oversized {
        /// Its length.
        len: usize,
        /// The most a sensor sends.
        max: usize,
    },
    /// Not a whole number of records.
    PartialRecord {
        /// Its length.
        len: usize,
    },
    /// A request is 8 bytes.
    RequestLength {
        /// Its length.
        len: usize,
    },
    /// A request starts with 0x1234.
    RequestHeader {
        /// What it started with.
        found: u16,
    },
    /// Not one of the RDT commands.
    UnknownCommand {
        /// The command word.
        code: u16,
    },
}

impl std::fmt::Display for RdtError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RdtError::Truncated { len } => write!(f, "RDT datagram of {len} bytes: expected at least one record of {RECORD_LEN}"),
            RdtError::Oversized { len, max } => write!(f, "RDT datagram of {len} bytes: expected at most {max} ({MAX_RECORDS} records)"),
            RdtError::PartialRecord { len } => write!(f, "RDT datagram of {len} bytes: expected a multiple of {RECORD_LEN}"),
            RdtError::RequestLength { len } => write!(f, "RDT request of {len} bytes: expected {REQUEST_LEN}"),
            RdtError::RequestHeader { found } => write!(f, "RDT request header {found:#06x}: expected {REQUEST_HEADER:#06x}"),
            RdtError::UnknownCommand { code } => write!(f, "RDT command {code:#06x}: expected 0, 2, 3, 0x41 or 0x42"),
        }
    }
}

impl std::error::Error for RdtError {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_is_big_endian_in_the_manuals_order() {
        let r = Record { rdt_sequence: 1, ft_sequence: 0x0102_0304, status: STATUS_ERROR, counts: [-1, 2, -3, 4, -5, 1_000_000] };
        let b = r.encode();
        assert_eq!(&b[0..4], &[0, 0, 0, 1]);
        assert_eq!(&b[4..8], &[1, 2, 3, 4]);
        assert_eq!(&b[8..12], &[0x80, 0, 0, 0]);
        assert_eq!(&b[12..16], &[0xff, 0xff, 0xff, 0xff]);
        assert_eq!(&b[32..36], &1_000_000i32.to_be_bytes());
        assert_eq!(Record::decode(&b), r);
        let s = r.scaled(&CountsPerUnit::new(1e6, 1e6).unwrap());
        assert_eq!(s[5], 1.0);
        assert_eq!(s[0], -1e-6);
    }

    #[test]
    fn a_request_is_eight_bytes_with_its_header() {
        let q = Request { command: Command::StartRealTime, sample_count: 0 };
        assert_eq!(q.encode(), [0x12, 0x34, 0, 2, 0, 0, 0, 0]);
        assert_eq!(Request::decode(&q.encode()), Ok(q));
        let bias = Request { command: Command::SetSoftwareBias, sample_count: 0 }.encode();
        assert_eq!(bias[3], 0x42);
        assert_eq!(Request::decode(&[0x12, 0x34, 0, 9, 0, 0, 0, 0]), Err(RdtError::UnknownCommand { code: 9 }));
        assert_eq!(Request::decode(&[0x43, 0x21, 0, 2, 0, 0, 0, 0]), Err(RdtError::RequestHeader { found: 0x4321 }));
        assert_eq!(Request::decode(&[0x12, 0x34, 0, 2]), Err(RdtError::RequestLength { len: 4 }));
    }

    #[test]
    fn datagrams_of_the_wrong_length_are_refused_with_the_length() {
        assert_eq!(records(&[0u8; 35]).err(), Some(RdtError::Truncated { len: 35 }));
        assert_eq!(records(&[0u8; 37]).err(), Some(RdtError::PartialRecord { len: 37 }));
        assert_eq!(records(&[0u8; 36 * 41]).err(), Some(RdtError::Oversized { len: 1476, max: 1440 }));
        assert_eq!(records(&[0u8; 72]).unwrap().len(), 2);
        assert!(records(&[]).is_err());
        assert!(CountsPerUnit::new(0.0, 1.0).is_err() && CountsPerUnit::new(f64::NAN, 1.0).is_err());
    }
}
