#![no_main]

//! The RON reader of pipeline files: an error with spans inside the text, or a pipeline.

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Err(d) = supple_runtime::pipeline::parse_str("fuzz.ron", text, ".".into(), &[]) {
        for e in &d.0 {
            assert!(e.span.start <= e.span.end && e.span.end <= text.len(), "{e:?}");
        }
    }
});
