//! The NatNet path on any bytes: the source's frame walk in both layouts, and the natnet
//! crate's decoders the client runs on the server information and model definitions.
//! Where the crate decodes a frame strictly, the walk must agree with it, body for body.
#![no_main]

use libfuzzer_sys::fuzz_target;
use natnet::{FrameOfData, ModelDef, ParsePolicy, ServerInfo, Version};
use supple_optitrack::frame::{parse_frame, Layout};

fuzz_target!(|data: &[u8]| {
    for v in [Version::new(3, 0, 0, 0), Version::new(4, 0, 0, 0), Version::new(4, 1, 0, 0)] {
        let layout = Layout::of(v).unwrap();
        let walked = parse_frame(data, layout);
        if let Ok(f) = &walked {
            for b in f.bodies() {
                let _ = b.tracking_valid();
            }
            let _ = f.timing.latency_s(10_000_000);
        }
        if data.len() >= 4 && data[0..2] == [7, 0] {
            if let Ok(full) = FrameOfData::parse_with_policy(data, v, ParsePolicy::Strict) {
                let f = walked.expect("the crate decoded a frame the walk refused");
                assert_eq!(f.frame_number, full.frame_number);
                let a: Vec<_> =
                    f.bodies().map(|b| (b.id, b.position.map(f32::to_bits), b.orientation.map(f32::to_bits), b.params)).collect();
                let b: Vec<_> = full
                    .rigid_bodies
                    .iter()
                    .map(|b| (b.id, b.position.map(f32::to_bits), b.orientation.map(f32::to_bits), b.params))
                    .collect();
                assert_eq!(a, b);
                assert_eq!(f.timing.transmit, full.timing.transmit);
                assert_eq!(f.params, full.params);
            }
        }
        if data.len() >= 4 {
            let _ = ModelDef::parse_payload_with_policy(&data[4..], v, ParsePolicy::Compatible);
        }
    }
    let _ = ServerInfo::parse(data);
});
