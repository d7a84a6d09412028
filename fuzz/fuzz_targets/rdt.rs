//! The RDT decoders on any bytes: a datagram of records (the source's path), a request
//! (the simulator's), and the calibration page (when the bytes are text).
#![no_main]

use libfuzzer_sys::fuzz_target;
use supple_netft::rdt::{records, Request, RECORD_LEN};

fuzz_target!(|data: &[u8]| {
    if let Ok(rs) = records(data) {
        let n = rs.len();
        assert_eq!(n * RECORD_LEN, data.len());
        // decoding and re-encoding is the identity
        for (i, r) in rs.enumerate() {
            assert_eq!(&r.encode()[..], &data[i * RECORD_LEN..(i + 1) * RECORD_LEN]);
        }
    }
    if let Ok(q) = Request::decode(data) {
        assert_eq!(&q.encode()[..], data);
    }
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = supple_netft::calibration::parse_page(text);
    }
});
