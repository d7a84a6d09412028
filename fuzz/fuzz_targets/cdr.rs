#![no_main]

//! Every message type's CDR decoder: whatever decodes re-encodes to bytes that decode to the
//! same bytes again (NaN payloads are legal CDR, so the bytes are compared, not the floats).

use libfuzzer_sys::fuzz_target;
use supple_msgs::MsgType;

fuzz_target!(|data: &[u8]| {
    for ty in MsgType::ALL {
        if let Ok(m) = ty.decode(data) {
            let mut again = Vec::new();
            m.encode_into(&mut again);
            let mut twice = Vec::new();
            ty.decode(&again).expect("a re-encoded payload decodes").encode_into(&mut twice);
            assert_eq!(again, twice);
        }
    }
});
