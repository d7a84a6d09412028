//! Motive's datagrams one after another, as a tool reads a saved stream (`supple natnet
//! decode`): the server information sets the NatNet version and the clock, the model
//! definitions name the rigid bodies, and a frame is walked under the version they set.

use crate::frame::{parse_frame, FrameView, Layout};
use natnet::Version;

/// One datagram, decoded.
pub enum Datagram<'a> {
    /// The server information (`NAT_SERVERINFO`).
    ServerInfo(natnet::ServerInfo),
    /// The model definitions (`NAT_MODELDEF`); their rigid bodies now name the ids.
    ModelDefinitions(natnet::ModelDef),
    /// A frame of data (`NAT_FRAMEOFDATA`), walked in place.
    Frame(FrameView<'a>),
    /// Any other message: its id and size.
    Other {
        /// The message id.
        id: u16,
        /// Its size, bytes.
        bytes: usize,
    },
}

/// What the datagrams so far have set: the version, the clock, the rigid bodies' names.
#[derive(Default)]
pub struct DatagramReader {
    version: Option<Version>,
    fixed_version: bool,
    clock_hz: Option<u64>,
    names: Vec<(i32, String)>,
}

impl DatagramReader {
    /// A reader; `version`, if given, holds over what a server information says.
    pub fn new(version: Option<Version>) -> DatagramReader {
        DatagramReader { version, fixed_version: version.is_some(), ..Default::default() }
    }

    /// The high-resolution clock's frequency, Hz, once a server information gave it.
    pub fn clock_hz(&self) -> Option<u64> {
        self.clock_hz
    }

    /// The rigid bodies the last model definitions named: (id, name).
    pub fn names(&self) -> &[(i32, String)] {
        &self.names
    }

    /// The name of rigid body `id`, if the model definitions gave one.
    pub fn name_of(&self, id: i32) -> Option<&str> {
        self.names.iter().find(|(i, _)| *i == id).map(|(_, n)| n.as_str())
    }

    /// Decodes one datagram; a refusal says what was wrong (a frame or model definitions
    /// before the version is known, a version supple does not read, bytes that do not
    /// decode). A refused datagram leaves what was set as it was.
    pub fn read<'a>(&mut self, bytes: &'a [u8]) -> Result<Datagram<'a>, String> {
        let id = match bytes {
            [a, b, ..] => u16::from_le_bytes([*a, *b]),
            _ => return Err("shorter than a NatNet header".into()),
        };
        match id {
            natnet::NAT_SERVERINFO => {
                let i = natnet::ServerInfo::parse(bytes).map_err(|e| e.to_string())?;
                if !self.fixed_version {
                    self.version = Some(i.protocol_version);
                }
                self.clock_hz = Some(i.high_res_clock_frequency);
                Ok(Datagram::ServerInfo(i))
            }
            natnet::NAT_MODELDEF => {
                let ver = self.version.ok_or("model definitions before any server information: give --version")?;
                let m = natnet::ModelDef::parse(bytes, ver).map_err(|e| e.to_string())?;
                self.names = m
                    .datasets
                    .iter()
                    .filter_map(|d| match d {
                        natnet::DataSet::RigidBody(b) => Some((b.id, b.name.clone())),
                        _ => None,
                    })
                    .collect();
                Ok(Datagram::ModelDefinitions(m))
            }
            natnet::NAT_FRAMEOFDATA => {
                let ver = self.version.ok_or("a frame before any server information: give --version")?;
                let layout = Layout::of(ver).ok_or_else(|| format!("NatNet {ver}: supple reads 3.0 to 4.1"))?;
                Ok(Datagram::Frame(parse_frame(bytes, layout).map_err(|e| e.to_string())?))
            }
            other => Ok(Datagram::Other { id: other, bytes: bytes.len() }),
        }
    }
}
