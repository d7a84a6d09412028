//! The client side of RDT: a UDP socket to one sensor, the requests, and the records that
//! come back with their sequence gaps, status errors and refused datagrams counted. Used
//! by the `netft` source and by `supple netft stream`.

use crate::rdt::{self, Command, Record, Request, MAX_RECORDS, RDT_PORT, RECORD_LEN};
use std::io::ErrorKind;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::time::{Duration, Instant};

/// What a client has seen since it was opened.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RdtStats {
    /// Datagrams of records taken.
    pub datagrams: u64,
    /// Records taken.
    pub records: u64,
    /// Records missing by the RDT sequence (lost on the way, or injected gaps).
    pub lost: u64,
    /// Records whose sequence went back (reordered or duplicated): dropped.
    pub out_of_order: u64,
    /// Records whose status word was not 0.
    pub status_errors: u64,
    /// Datagrams refused: truncated, oversized, not whole records.
    pub malformed: u64,
    /// Datagrams from another address than the sensor's: dropped.
    pub foreign: u64,
}

impl supple_plugin_api::Counts for RdtStats {
    fn counts(&self) -> Vec<(&'static str, u64)> {
        vec![
            ("records", self.records),
            ("datagrams", self.datagrams),
            ("lost", self.lost),
            ("out_of_order", self.out_of_order),
            ("status_errors", self.status_errors),
            ("malformed", self.malformed),
            ("foreign", self.foreign),
        ]
    }
}

/// A socket to one sensor.
pub struct RdtClient {
    socket: UdpSocket,
    sensor: SocketAddr,
    buf: Box<[u8; RECORD_LEN * MAX_RECORDS + 1]>,
    last_rdt: Option<u32>,
    /// Counts so far.
    pub stats: RdtStats,
    /// The status word of the latest record.
    pub last_status: u32,
}

/// The socket address of a sensor: `host` (port 49152) or `host:port`.
pub fn sensor_addr(text: &str) -> Result<SocketAddr, String> {
    let with_port = if text.parse::<SocketAddr>().is_ok()
        || text.rsplit_once(':').is_some_and(|(h, p)| !h.ends_with(':') && p.parse::<u16>().is_ok())
    {
        text.to_string()
    } else {
        format!("{text}:{RDT_PORT}")
    };
    with_port
        .to_socket_addrs()
        .map_err(|e| format!("the sensor address {text:?}: {e} (expected host or host:port)"))?
        .next()
        .ok_or_else(|| format!("the sensor address {text:?} names no address"))
}

/// Receive buffer asked of the kernel: some 0.5 s of a 7 kHz stream however long the
/// reader is away (the kernel caps it at its `rmem_max`).
const RECV_BUFFER: usize = 4 << 20;

impl RdtClient {
    /// A non-blocking socket bound to `bind` (an ephemeral port of the sensor's address
    /// family by default) for the sensor at `sensor`.
    pub fn open(sensor: &str, bind: Option<&str>) -> Result<RdtClient, String> {
        let sensor = sensor_addr(sensor)?;
        let bind: SocketAddr = match bind {
            Some(b) => b.parse().map_err(|_| format!("the bind address {b:?}: expected ip:port"))?,
            None if sensor.is_ipv4() => "0.0.0.0:0".parse().unwrap_or(sensor),
            None => "[::]:0".parse().unwrap_or(sensor),
        };
        let s = socket2::Socket::new(socket2::Domain::for_address(bind), socket2::Type::DGRAM, Some(socket2::Protocol::UDP))
            .map_err(|e| format!("a UDP socket: {e}"))?;
        let _ = s.set_recv_buffer_size(RECV_BUFFER);
        s.bind(&bind.into()).map_err(|e| format!("binding {bind} for the Net F/T: {e}"))?;
        s.set_nonblocking(true).map_err(|e| format!("{e}"))?;
        Ok(RdtClient {
            socket: s.into(),
            sensor,
            buf: Box::new([0; RECORD_LEN * MAX_RECORDS + 1]),
            last_rdt: None,
            stats: RdtStats::default(),
            last_status: 0,
        })
    }

    /// The sensor's address.
    pub fn sensor(&self) -> SocketAddr {
        self.sensor
    }

    /// Sends a request. Starting a stream forgets the previous stream's sequence (the
    /// sensor counts anew).
    pub fn send(&mut self, command: Command, sample_count: u32) -> Result<(), String> {
        if matches!(command, Command::StartRealTime | Command::StartBuffered) {
            self.last_rdt = None;
        }
        self.socket
            .send_to(&Request { command, sample_count }.encode(), self.sensor)
            .map(drop)
            .map_err(|e| format!("sending {command:?} to the Net F/T at {}: {e}", self.sensor))
    }

    /// Takes every datagram queued on the socket, handing each good record to `each`;
    /// returns the records taken. Never blocks.
    pub fn poll(&mut self, mut each: impl FnMut(&Record)) -> usize {
        let mut taken = 0;
        // bounded: a flood cannot hold the caller here (10 × the most a sensor sends in
        // a millisecond, in its largest batches)
        for _ in 0..4096 {
            match self.socket.recv_from(&mut self.buf[..]) {
                Ok((n, from)) => taken += self.take(n, from, &mut each),
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                // an ICMP "port unreachable" from an earlier request, or an interrupted
                // call: nothing to read now
                Err(_) => break,
            }
        }
        taken
    }

    /// Waits up to `timeout` for records, then takes what is queued (for the tools).
    pub fn wait(&mut self, timeout: Duration, mut each: impl FnMut(&Record)) -> usize {
        let deadline = Instant::now() + timeout;
        loop {
            let n = self.poll(&mut each);
            if n > 0 || Instant::now() >= deadline {
                return n;
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    }

    fn take(&mut self, n: usize, from: SocketAddr, each: &mut impl FnMut(&Record)) -> usize {
        if from != self.sensor {
            self.stats.foreign += 1;
            return 0;
        }
        let Ok(records) = rdt::records(&self.buf[..n]) else {
            self.stats.malformed += 1;
            return 0;
        };
        self.stats.datagrams += 1;
        let mut taken = 0;
        for r in records {
            // every record carries its own sequence number, in a batch too
            if let Some(last) = self.last_rdt {
                let step = r.rdt_sequence.wrapping_sub(last);
                if step == 0 || step > u32::MAX / 2 {
                    self.stats.out_of_order += 1;
                    continue;
                }
                self.stats.lost += u64::from(step - 1);
            }
            self.last_rdt = Some(r.rdt_sequence);
            if r.status != 0 {
                self.stats.status_errors += 1;
            }
            self.last_status = r.status;
            self.stats.records += 1;
            taken += 1;
            each(&r);
        }
        taken
    }
}
