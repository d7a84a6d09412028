//! Demonstrations at scale, for the loading and fitting figures in BENCHMARKS.md ("Fitting
//! at scale"): `DEMOS` CSV files of `POINTS` rows in all, D = 9 (x, F, T), P = 2 (the base
//! and one frame placed at random per demonstration, constant within it, or moving with
//! `moving`), five phases each seen in one of the frames.
//!
//!   cargo run --release -p supple-tpgmm --example scale -- DIR POINTS DEMOS [moving]
//!
//! Numbers are written as a recording would hold them: ξ to 6 decimals, the frames to 9,
//! t to 3 (1 kHz).

use nalgebra::{Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use std::io::Write;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: scale DIR POINTS DEMOS [moving]";
    let dir = std::path::PathBuf::from(args.first().ok_or(usage)?);
    let points: usize = args.get(1).ok_or(usage)?.parse()?;
    let demos: usize = args.get(2).ok_or(usage)?.parse()?;
    let moving = args.get(3).is_some_and(|a| a == "moving");
    if demos == 0 || points < demos {
        return Err("POINTS must be at least DEMOS, and DEMOS at least 1".into());
    }
    std::fs::create_dir_all(&dir)?;
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(17);
    let header = supple_tpgmm::data::demo_columns(9, 2).join(",");
    // the phases' means in their frame: x (m), F (N), T (N·m)
    let phases: Vec<[f64; 9]> = (0..5).map(|_| std::array::from_fn(|c| rng.random::<f64>() * if c < 3 { 0.3 } else { 10.0 })).collect();
    let mut bytes = 0u64;
    for m in 0..demos {
        let rows = points / demos + usize::from(m < points % demos);
        let path = dir.join(format!("demo{m:03}.csv"));
        let mut out = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(&path)?);
        writeln!(out, "{header}")?;
        let axis = Vector3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
        let angle = rng.random::<f64>() * std::f64::consts::TAU;
        let place = Vector3::new(rng.random::<f64>(), rng.random::<f64>(), rng.random::<f64>());
        for n in 0..rows {
            let (r, p) = if moving {
                let s = n as f64 / rows as f64;
                (Rotation3::from_scaled_axis(axis.normalize() * (angle + s)), place + Vector3::new(0.1 * s, 0.0, 0.0))
            } else {
                (Rotation3::from_scaled_axis(axis.normalize() * angle), place)
            };
            let phase = n * 5 / rows;
            let mu = phases[phase];
            let local: [f64; 9] = std::array::from_fn(|c| {
                let z: f64 = StandardNormal.sample(&mut rng);
                mu[c] + z * if c < 3 { 0.005 } else { 0.5 }
            });
            // even phases are seen in frame 1 (ξ = A x + b), odd ones in the base
            let xi: [f64; 9] = if phase.is_multiple_of(2) {
                std::array::from_fn(|c| {
                    let blk = c / 3;
                    let v = r * Vector3::new(local[blk * 3], local[blk * 3 + 1], local[blk * 3 + 2]);
                    v[c % 3] + if blk == 0 { p[c] } else { 0.0 }
                })
            } else {
                local
            };
            write!(out, "{:.3}", n as f64 * 0.001)?;
            for v in xi {
                write!(out, ",{v:.6}")?;
            }
            for rr in 0..9 {
                for c in 0..9 {
                    out.write_all(if rr == c { b",1" } else { b",0" })?;
                }
            }
            out.write_all(b",0,0,0,0,0,0,0,0,0")?;
            for rr in 0..9 {
                for c in 0..9 {
                    if rr / 3 == c / 3 {
                        write!(out, ",{:.9}", r[(rr % 3, c % 3)])?;
                    } else {
                        out.write_all(b",0")?;
                    }
                }
            }
            for rr in 0..9 {
                if rr < 3 {
                    write!(out, ",{:.9}", p[rr])?;
                } else {
                    out.write_all(b",0")?;
                }
            }
            out.write_all(b"\n")?;
        }
        out.flush()?;
        bytes += std::fs::metadata(&path)?.len();
    }
    eprintln!(
        "{points} points in {demos} files, {:.1} MB, {} B a row, frames {}",
        bytes as f64 / 1e6,
        bytes / points as u64,
        if moving { "moving" } else { "constant" }
    );
    Ok(())
}
