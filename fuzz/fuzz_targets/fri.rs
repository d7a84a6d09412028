//! The FRI decoders on any bytes: a measurement (the sink's path) and a command (the KRC
//! simulator's). What decodes re-encodes to bytes that decode to the same bits.
#![no_main]

use libfuzzer_sys::fuzz_target;
use supple_fri::packet::{Command, Measurement, COMMAND_LEN, MEASUREMENT_LEN};

fuzz_target!(|data: &[u8]| {
    if let Ok(m) = Measurement::decode(data) {
        let mut a = [0u8; MEASUREMENT_LEN];
        m.encode(&mut a);
        let mut b = [0u8; MEASUREMENT_LEN];
        Measurement::decode(&a).expect("what was encoded decodes").encode(&mut b);
        assert_eq!(a, b);
        // every byte but the KRL fill word is the input's
        assert_eq!(&a[..138], &data[..138]);
        assert_eq!(&a[140..], &data[140..]);
    }
    if let Ok(c) = Command::decode(data) {
        let mut a = [0u8; COMMAND_LEN];
        c.encode(&mut a);
        assert_eq!(&a[..138], &data[..138]);
        assert_eq!(&a[140..], &data[140..]);
    }
});
