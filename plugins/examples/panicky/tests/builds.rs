//! Building this test makes cargo build the library itself (with its cdylib), which the
//! runtime's loader tests open.
#[test]
fn library_builds() {}
