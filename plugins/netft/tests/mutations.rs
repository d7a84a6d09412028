//! Mutated and random datagrams against the RDT decoders: never a panic; a datagram is
//! taken only whole (whole records, 1 to 40) and then decodes and re-encodes to itself.
//! (The long campaign is `fuzz/`: cargo-fuzz on nightly; this runs in every test run.)

use rand::{Rng, SeedableRng};
use supple_netft::rdt::{records, Record, Request, MAX_RECORDS, RECORD_LEN};

#[test]
fn mutated_datagrams_are_taken_whole_or_refused() {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(45);
    let mut taken = 0;
    for _ in 0..300_000 {
        let k = rng.random_range(1..=3);
        let mut d: Vec<u8> =
            (0..k).flat_map(|i| Record { rdt_sequence: i, ft_sequence: 9, status: 0, counts: [1, -2, 3, -4, 5, -6] }.encode()).collect();
        match rng.random_range(0..4) {
            0 => d.truncate(rng.random_range(0..=d.len())),
            1 => d.extend((0..rng.random_range(1..1600)).map(|_| rng.random::<u8>())),
            2 => d = (0..rng.random_range(0..1600)).map(|_| rng.random()).collect(),
            _ => {
                let i = rng.random_range(0..d.len());
                d[i] = rng.random();
            }
        }
        match records(&d) {
            Ok(rs) => {
                assert!(d.len().is_multiple_of(RECORD_LEN) && (1..=MAX_RECORDS).contains(&(d.len() / RECORD_LEN)));
                for (i, r) in rs.enumerate() {
                    assert_eq!(&r.encode()[..], &d[i * RECORD_LEN..(i + 1) * RECORD_LEN]);
                }
                taken += 1;
            }
            Err(e) => assert!(!e.to_string().is_empty()),
        }
        if let Ok(q) = Request::decode(&d[..d.len().min(8)]) {
            assert_eq!(&q.encode()[..], &d[..8]);
        }
    }
    assert!(taken > 10_000, "{taken}");
}
