//! CDR (XCDR1, little-endian) encoding as ROS 2 uses it.
//!
//! Layout rules (OMG CDR, as in Fast-CDR's "DDS CDR" mode): a 4-byte encapsulation
//! header `00 01 00 00` (CDR_LE, options 0), then the body. Primitives are aligned to
//! their own size (at most 8), measured from the start of the body, not of the buffer.
//! A string is a `u32` length that counts the terminating NUL, the bytes, then the NUL.
//! A sequence is a `u32` element count, then the elements; a fixed array has no count.

use std::fmt;

/// The encapsulation header of a little-endian plain-CDR payload.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Writes a CDR payload into a caller-owned buffer (cleared first, allocation reused).
pub struct CdrWriter<'a> {
    buf: &'a mut Vec<u8>,
}

impl<'a> CdrWriter<'a> {
    /// Clears `buf` and writes the encapsulation header.
    pub fn new(buf: &'a mut Vec<u8>) -> Self {
        buf.clear();
        buf.extend_from_slice(&CDR_LE_HEADER);
        CdrWriter { buf }
    }
    fn align(&mut self, n: usize) {
        let pos = self.buf.len() - 4;
        let pad = (n - pos % n) % n;
        self.buf.resize(self.buf.len() + pad, 0);
    }
    /// Writes a `u8`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// Writes a `bool` as one byte, 0 or 1.
    pub fn bool(&mut self, v: bool) {
        self.buf.push(v as u8);
    }
    /// Writes an aligned `u32`.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// Writes an aligned `i32`.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// Writes an aligned `f64`.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// Writes a string: length including the NUL, bytes, NUL.
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
    /// Writes a fixed-size `f64` array (no count).
    pub fn f64_array(&mut self, v: &[f64]) {
        for &x in v {
            self.f64(x);
        }
    }
    /// Writes a `f64` sequence: count, then the elements.
    pub fn f64_seq(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        self.f64_array(v);
    }
    /// Writes a `u32` sequence: count, then the elements.
    pub fn u32_seq(&mut self, v: &[u32]) {
        self.u32(v.len() as u32);
        for &x in v {
            self.u32(x);
        }
    }
    /// Writes a `u8` sequence (`uint8[]`): count, then the bytes.
    pub fn bytes_seq(&mut self, v: &[u8]) {
        self.u32(v.len() as u32);
        self.buf.extend_from_slice(v);
    }
    /// Writes a sequence of strings: count, then each string.
    pub fn string_seq(&mut self, v: &[String]) {
        self.u32(v.len() as u32);
        for s in v {
            self.string(s);
        }
    }
}

/// What went wrong while decoding, and at which byte offset of the payload.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CdrError {
    /// Byte offset in the payload (including the 4-byte header) where decoding failed.
    pub offset: usize,
    /// What was found instead of what was expected.
    pub kind: CdrErrorKind,
}

/// The kinds of CDR decoding errors.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CdrErrorKind {
    /// The payload is shorter than the 4-byte encapsulation header.
    MissingHeader,
    /// The encapsulation header is not `00 01 00 00` (little-endian plain CDR).
    UnsupportedEncapsulation([u8; 4]),
    /// The payload ended while `needed` more bytes were expected for `what`.
    UnexpectedEnd {
        /// What was being read.
        what: &'static str,
        /// Bytes needed.
        needed: usize,
        /// Bytes left.
        remaining: usize,
    },
    /// A length or count field is larger than what the rest of the payload can hold.
    LengthTooLarge {
        /// What was being read.
        what: &'static str,
        /// The length found.
        len: u32,
        /// Bytes left.
        remaining: usize,
    },
    /// A bool byte other than 0 or 1.
    InvalidBool(u8),
    /// A string of length 0 (CDR counts the NUL) or without its terminating NUL.
    StringNotTerminated,
    /// A string that is not UTF-8.
    InvalidUtf8,
}

impl fmt::Display for CdrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "CDR payload, byte {}: ", self.offset)?;
        match &self.kind {
            CdrErrorKind::MissingHeader => write!(f, "expected a 4-byte encapsulation header, the payload is shorter"),
            CdrErrorKind::UnsupportedEncapsulation(h) => write!(
                f,
                "expected encapsulation header 00 01 00 00 (little-endian CDR), found {:02x} {:02x} {:02x} {:02x}",
                h[0], h[1], h[2], h[3]
            ),
            CdrErrorKind::UnexpectedEnd { what, needed, remaining } => {
                write!(f, "expected {needed} more bytes for {what}, only {remaining} remain")
            }
            CdrErrorKind::LengthTooLarge { what, len, remaining } => {
                write!(f, "{what} declares length {len}, more than the {remaining} bytes that remain")
            }
            CdrErrorKind::InvalidBool(b) => write!(f, "expected a bool (0 or 1), found {b}"),
            CdrErrorKind::StringNotTerminated => write!(f, "expected a NUL-terminated string"),
            CdrErrorKind::InvalidUtf8 => write!(f, "expected a UTF-8 string"),
        }
    }
}

impl std::error::Error for CdrError {}

/// Reads a CDR payload; every read is bounds-checked.
pub struct CdrReader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header and positions the reader on the body.
    pub fn new(bytes: &'a [u8]) -> Result<Self, CdrError> {
        if bytes.len() < 4 {
            return Err(CdrError { offset: 0, kind: CdrErrorKind::MissingHeader });
        }
        let h = [bytes[0], bytes[1], bytes[2], bytes[3]];
        // Options bytes (2, 3) carry padding information in XCDR; plain CDR leaves them 0,
        // but ROS 2 readers ignore them, so only the representation id is checked.
        if h[0] != 0x00 || h[1] != 0x01 {
            return Err(CdrError { offset: 0, kind: CdrErrorKind::UnsupportedEncapsulation(h) });
        }
        Ok(CdrReader { bytes, pos: 4 })
    }
    /// Bytes not yet read.
    pub fn remaining(&self) -> usize {
        self.bytes.len() - self.pos
    }
    fn err(&self, kind: CdrErrorKind) -> CdrError {
        CdrError { offset: self.pos, kind }
    }
    fn align(&mut self, n: usize, what: &'static str) -> Result<(), CdrError> {
        let body = self.pos - 4;
        let pad = (n - body % n) % n;
        if pad > self.remaining() {
            return Err(self.err(CdrErrorKind::UnexpectedEnd { what, needed: pad, remaining: self.remaining() }));
        }
        self.pos += pad;
        Ok(())
    }
    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], CdrError> {
        if n > self.remaining() {
            return Err(self.err(CdrErrorKind::UnexpectedEnd { what, needed: n, remaining: self.remaining() }));
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    /// Reads a `u8`.
    pub fn u8(&mut self, what: &'static str) -> Result<u8, CdrError> {
        Ok(self.take(1, what)?[0])
    }
    /// Reads a `bool` (0 or 1; anything else is an error).
    pub fn bool(&mut self, what: &'static str) -> Result<bool, CdrError> {
        let at = self.pos;
        match self.u8(what)? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(CdrError { offset: at, kind: CdrErrorKind::InvalidBool(b) }),
        }
    }
    /// Reads an aligned `u32`.
    pub fn u32(&mut self, what: &'static str) -> Result<u32, CdrError> {
        self.align(4, what)?;
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    /// Reads an aligned `i32`.
    pub fn i32(&mut self, what: &'static str) -> Result<i32, CdrError> {
        Ok(self.u32(what)? as i32)
    }
    /// Reads an aligned `f64`.
    pub fn f64(&mut self, what: &'static str) -> Result<f64, CdrError> {
        self.align(8, what)?;
        let b = self.take(8, what)?;
        Ok(f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
    }
    /// Reads a string into `out` (reusing its allocation).
    pub fn string_into(&mut self, out: &mut String, what: &'static str) -> Result<(), CdrError> {
        let len = self.u32(what)?;
        if len as usize > self.remaining() {
            return Err(self.err(CdrErrorKind::LengthTooLarge { what, len, remaining: self.remaining() }));
        }
        let at = self.pos;
        if len == 0 {
            return Err(self.err(CdrErrorKind::StringNotTerminated));
        }
        let b = self.take(len as usize, what)?;
        let (text, nul) = b.split_at(b.len() - 1);
        if nul[0] != 0 {
            return Err(CdrError { offset: at, kind: CdrErrorKind::StringNotTerminated });
        }
        let s = std::str::from_utf8(text).map_err(|_| CdrError { offset: at, kind: CdrErrorKind::InvalidUtf8 })?;
        out.clear();
        out.push_str(s);
        Ok(())
    }
    /// Reads a string.
    pub fn string(&mut self, what: &'static str) -> Result<String, CdrError> {
        let mut s = String::new();
        self.string_into(&mut s, what)?;
        Ok(s)
    }
    /// Reads a fixed-size `f64` array.
    pub fn f64_array<const N: usize>(&mut self, what: &'static str) -> Result<[f64; N], CdrError> {
        let mut a = [0.0; N];
        for x in a.iter_mut() {
            *x = self.f64(what)?;
        }
        Ok(a)
    }
    /// Reads a sequence count and checks that `count × min_elem_bytes` can still fit.
    pub(crate) fn count(&mut self, min_elem_bytes: usize, what: &'static str) -> Result<usize, CdrError> {
        let len = self.u32(what)?;
        if (len as usize).saturating_mul(min_elem_bytes) > self.remaining() {
            return Err(self.err(CdrErrorKind::LengthTooLarge { what, len, remaining: self.remaining() }));
        }
        Ok(len as usize)
    }
    /// Reads a `u32` sequence.
    pub fn u32_seq(&mut self, what: &'static str) -> Result<Vec<u32>, CdrError> {
        let n = self.count(4, what)?;
        let mut v = Vec::with_capacity(n);
        for _ in 0..n {
            v.push(self.u32(what)?);
        }
        Ok(v)
    }
    /// Reads a `u8` sequence (`uint8[]`).
    pub fn bytes_seq(&mut self, what: &'static str) -> Result<Vec<u8>, CdrError> {
        let n = self.count(1, what)?;
        Ok(self.take(n, what)?.to_vec())
    }
    /// Reads a `f64` sequence.
    pub fn f64_seq(&mut self, what: &'static str) -> Result<Vec<f64>, CdrError> {
        let n = self.count(8, what)?;
        let mut v = Vec::with_capacity(n);
        for _ in 0..n {
            v.push(self.f64(what)?);
        }
        Ok(v)
    }
    /// Reads a `f64` sequence into `out` (reusing its allocation).
    pub fn f64_seq_into(&mut self, out: &mut Vec<f64>, what: &'static str) -> Result<(), CdrError> {
        let n = self.count(8, what)?;
        out.clear();
        for _ in 0..n {
            out.push(self.f64(what)?);
        }
        Ok(())
    }
    /// Reads a sequence of strings into `out` (reusing its strings' allocations).
    pub fn string_seq_into(&mut self, out: &mut Vec<String>, what: &'static str) -> Result<(), CdrError> {
        let n = self.count(5, what)?;
        out.truncate(n);
        for k in 0..n {
            match out.get_mut(k) {
                Some(s) => self.string_into(s, what)?,
                None => out.push(self.string(what)?),
            }
        }
        Ok(())
    }
    /// Reads a sequence of strings.
    pub fn string_seq(&mut self, what: &'static str) -> Result<Vec<String>, CdrError> {
        // Each string needs at least its 4-byte length and its NUL.
        let n = self.count(5, what)?;
        let mut v = Vec::with_capacity(n);
        for _ in 0..n {
            v.push(self.string(what)?);
        }
        Ok(v)
    }
}
