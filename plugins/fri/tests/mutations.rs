//! Mutated and random datagrams against the FRI decoders: never a panic; what decodes is a
//! whole datagram of the right size, id and size field, and re-encodes to its own bytes
//! (but the KRL fill word). (The long campaign is `fuzz/`: cargo-fuzz on nightly.)

use rand::{Rng, SeedableRng};
use supple_fri::packet::{Command, Measurement, Quality, State, COMMAND_LEN, MEASUREMENT_LEN};

#[test]
fn mutated_datagrams_decode_whole_or_not_at_all() {
    let mut seed_m = [0u8; MEASUREMENT_LEN];
    let mut m = Measurement::default();
    m.interface.state = State::Command;
    m.interface.quality = Quality::Perfect;
    m.encode(&mut seed_m);
    let mut seed_c = [0u8; COMMAND_LEN];
    Command::default().encode(&mut seed_c);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1005);
    let (mut decoded, mut n) = (0, 0);
    for _ in 0..300_000 {
        let mut d = if rng.random_bool(0.5) { seed_m.to_vec() } else { seed_c.to_vec() };
        match rng.random_range(0..5) {
            0 => d.truncate(rng.random_range(0..=d.len())),
            1 => d.extend((0..rng.random_range(1..64)).map(|_| rng.random::<u8>())),
            2 => d = (0..rng.random_range(0..1000)).map(|_| rng.random()).collect(),
            _ => {
                for _ in 0..rng.random_range(1..8) {
                    let i = rng.random_range(0..d.len());
                    d[i] = rng.random();
                }
            }
        }
        n += 1;
        if let Ok(m) = Measurement::decode(&d) {
            let mut a = [0u8; MEASUREMENT_LEN];
            m.encode(&mut a);
            assert_eq!((&a[..138], &a[140..]), (&d[..138], &d[140..]));
            decoded += 1;
        }
        if let Ok(c) = Command::decode(&d) {
            let mut a = [0u8; COMMAND_LEN];
            c.encode(&mut a);
            assert_eq!((&a[..138], &a[140..]), (&d[..138], &d[140..]));
            decoded += 1;
        }
    }
    // byte changes in the body keep a datagram decodable; cuts, growth and noise do not
    assert!(decoded > 50_000 && decoded < n, "{decoded} of {n}");
}
