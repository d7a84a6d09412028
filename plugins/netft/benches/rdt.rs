//! Decoding RDT: one 36-byte record, and a datagram's records checked and scaled to N and
//! N·m (what the source does with each). Goal: under 50 ns a record.
//!
//! cargo bench -p supple-netft --bench rdt

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use supple_netft::rdt::{records, CountsPerUnit, Record, RECORD_LEN};

fn bench(c: &mut Criterion) {
    let r = Record {
        rdt_sequence: 123_456,
        ft_sequence: 987_654,
        status: 0,
        counts: [1_234_567, -2_345_678, 19_620_000, 12_345, -23_456, 34_567],
    };
    let one = r.encode();
    let ten: Vec<u8> = (0..10).flat_map(|_| r.encode()).collect();
    let scale = CountsPerUnit { force: 1e6, torque: 1e6 };
    let mut g = c.benchmark_group("rdt");
    g.bench_function("decode_one_record", |b| b.iter(|| Record::decode(black_box(&one))));
    g.bench_function("datagram_of_one_record_checked_and_scaled", |b| {
        b.iter(|| {
            let mut s = [0.0; 6];
            for r in records(black_box(&one[..])).unwrap() {
                s = r.scaled(&scale);
            }
            s
        })
    });
    g.bench_function("datagram_of_ten_records_checked_and_scaled", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for r in records(black_box(&ten[..])).unwrap() {
                s += r.scaled(&scale)[2];
            }
            s
        })
    });
    assert_eq!(one.len(), RECORD_LEN);
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
