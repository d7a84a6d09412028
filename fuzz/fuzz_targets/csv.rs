#![no_main]

//! A CSV demonstration's bytes: an error, or data whose every value is finite.

use libfuzzer_sys::fuzz_target;
use supple_tpgmm::data::{read_csv_from, TaskData};

fuzz_target!(|data: &[u8]| {
    let mut d = TaskData::new(0, 2);
    if read_csv_from("fuzz.csv", &mut &data[..], &mut d, &mut |_| {}).is_ok() {
        assert!(d.xi.iter().chain(&d.t).chain(&d.frame_a).chain(&d.frame_b).all(|v| v.is_finite()));
    }
});
