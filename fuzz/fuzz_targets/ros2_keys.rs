#![no_main]

//! What arrives from a ROS 2 peer over Zenoh: liveliness tokens' keys, their QoS part, and
//! rmw_zenoh's 33-byte attachments. An error or a value; a token that parses writes back a
//! key that parses to the same entity, and an attachment re-encodes to its first 33 bytes.

use libfuzzer_sys::fuzz_target;
use supple_zenoh::ros2::{Attachment, Entity, Qos};

fuzz_target!(|data: &[u8]| {
    if let Ok(a) = Attachment::decode(data) {
        assert_eq!(&a.encode()[..], &data[..33]);
    }
    if let Ok(key) = std::str::from_utf8(data) {
        if let Ok(e) = Entity::parse(key) {
            assert_eq!(Entity::parse(&e.token_key()).as_ref(), Ok(&e));
        }
        let _ = Qos::decode(key);
    }
});
