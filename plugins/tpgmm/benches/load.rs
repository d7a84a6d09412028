//! Reading CSV demonstrations (issue 17, "fitting at scale"): MB/s of `read_csv` on one
//! file of 50,000 rows, D = 9, P = 2, with the frames constant (a table's place) and with
//! one frame moving at every row, written as `examples/scale.rs` writes them.
//!
//!   cargo bench -p supple-tpgmm --bench load
//!
//! The 400 k and 1 M point figures (several files, read in parallel, peak memory) come from
//! `supple fit` on the example's files (BENCHMARKS.md).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::io::Write;
use supple_tpgmm::{read_csv, TaskData};

const ROWS: usize = 50_000;

fn write(path: &std::path::Path, moving: bool) -> u64 {
    let mut out = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let h = supple_tpgmm::data::demo_columns(9, 2).join(",");
    writeln!(out, "{h}").unwrap();
    for n in 0..ROWS {
        let a = if moving { 0.3 + n as f64 * 1e-5 } else { 0.3 };
        let (s, c) = a.sin_cos();
        write!(out, "{:.3}", n as f64 * 0.001).unwrap();
        for v in 0..9 {
            write!(out, ",{:.6}", ((n * 7 + v * 13) % 1000) as f64 * 0.001 - 0.5).unwrap();
        }
        for r in 0..9 {
            for k in 0..9 {
                out.write_all(if r == k { b",1" } else { b",0" }).unwrap();
            }
        }
        out.write_all(b",0,0,0,0,0,0,0,0,0").unwrap();
        // blockdiag(R, R, R), R about z
        for r in 0..9 {
            for k in 0..9 {
                let v = match (r / 3 == k / 3, r % 3, k % 3) {
                    (false, _, _) => 0.0,
                    (true, 0, 0) | (true, 1, 1) => c,
                    (true, 0, 1) => -s,
                    (true, 1, 0) => s,
                    (true, 2, 2) => 1.0,
                    _ => 0.0,
                };
                write!(out, ",{v:.9}").unwrap();
            }
        }
        write!(out, ",{:.9},0.25,0.1,0,0,0,0,0,0", a).unwrap();
        out.write_all(b"\n").unwrap();
    }
    out.flush().unwrap();
    std::fs::metadata(path).unwrap().len()
}

fn bench(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("supple-load-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut g = c.benchmark_group("read_csv");
    g.sample_size(10);
    for (label, moving) in [("constant frames", false), ("a moving frame", true)] {
        let path = dir.join(format!("{}.csv", label.replace(' ', "_")));
        let bytes = write(&path, moving);
        g.throughput(Throughput::Bytes(bytes));
        g.bench_function(format!("{ROWS} rows, {label}"), |b| {
            b.iter(|| {
                let mut d = TaskData::new(0, 2);
                read_csv(&path, &mut d).unwrap();
                assert_eq!(d.len(), ROWS);
                d
            })
        });
    }
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
