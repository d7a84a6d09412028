#![no_main]

//! A recording's bytes through both readers (the chunk index where the file is finished,
//! record by record where it is not): an error or messages each of its topic's type.

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok((rec, _)) = supple_recording::decode_recording(std::path::Path::new("fuzz.mcap"), data) {
        for (t, _, m) in &rec.messages {
            assert_eq!(rec.topics[*t].ty, m.msg_type());
        }
    }
});
