#![allow(dead_code)]
//! Synthetic TP-GMM data with known frames and parameters.

use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use supple_tpgmm::TaskData;

pub struct Truth {
    pub mu: Vec<Vec<DVector<f64>>>,    // [k][j]
    pub sigma: Vec<Vec<DMatrix<f64>>>, // [k][j]
}

pub fn rng(seed: u64) -> rand_pcg::Pcg64Mcg {
    rand_pcg::Pcg64Mcg::seed_from_u64(seed)
}

pub fn normal(r: &mut rand_pcg::Pcg64Mcg) -> f64 {
    StandardNormal.sample(r)
}

pub fn random_spd(d: usize, scale: f64, r: &mut rand_pcg::Pcg64Mcg) -> DMatrix<f64> {
    let a = DMatrix::from_fn(d, d, |_, _| normal(r));
    (&a * a.transpose()) * (scale * scale / d as f64) + DMatrix::identity(d, d) * (scale * scale * 0.05)
}

/// A random frame: rotation-like (orthonormal from QR) times a scale, and an offset.
pub fn random_frame(d: usize, r: &mut rand_pcg::Pcg64Mcg) -> (DMatrix<f64>, DVector<f64>) {
    let m = DMatrix::from_fn(d, d, |_, _| normal(r));
    let q = m.qr().q();
    let s = 0.5 + (normal(r).abs() * 0.5).min(1.0);
    (q * s, DVector::from_fn(d, |_, _| normal(r) * 3.0))
}

/// Samples demonstrations: each demo gets its own P frames; each time step belongs to
/// component (step * K / len), and ξ is drawn from that component's product Gaussian.
pub fn sample(d: usize, p: usize, k: usize, demos: usize, len: usize, seed: u64) -> (TaskData, Truth) {
    let mut r = rng(seed);
    let truth = Truth {
        mu: (0..k).map(|_| (0..p).map(|_| DVector::from_fn(d, |_, _| normal(&mut r) * 4.0)).collect()).collect(),
        sigma: (0..k).map(|_| (0..p).map(|_| random_spd(d, 0.3, &mut r)).collect()).collect(),
    };
    let mut data = TaskData::new(d, p);
    for m in 0..demos {
        let frames: Vec<_> = (0..p).map(|_| random_frame(d, &mut r)).collect();
        let (mut t, mut xi, mut a, mut b) = (vec![], vec![], vec![], vec![]);
        for s in 0..len {
            let i = s * k / len;
            let mut lam = DMatrix::zeros(d, d);
            let mut eta = DVector::zeros(d);
            for (j, (aj, bj)) in frames.iter().enumerate() {
                let sg = aj * &truth.sigma[i][j] * aj.transpose();
                let mu = aj * &truth.mu[i][j] + bj;
                let inv = sg.try_inverse().unwrap();
                eta += &inv * mu;
                lam += inv;
            }
            let cov = lam.clone().try_inverse().unwrap();
            let mean = &cov * eta;
            let l = cov.cholesky().unwrap().l();
            let z = DVector::from_fn(d, |_, _| normal(&mut r));
            let x = mean + l * z;
            t.push(s as f64 * 0.01);
            xi.extend(x.iter());
            for (aj, bj) in &frames {
                for rr in 0..d {
                    for cc in 0..d {
                        a.push(aj[(rr, cc)]);
                    }
                }
                b.extend(bj.iter());
            }
        }
        data.push_demo(&format!("demo{m}"), &t, &xi, &a, &b, None).unwrap();
    }
    (data, truth)
}

/// The four PbDlib demonstrations (D = 3: t, x1, x2; P = 2 frames, constant within a
/// demonstration), one TaskData each; None, saying so, where the shared data is absent.
pub fn pbdlib_demos() -> Option<Vec<TaskData>> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/pbdlib-tpgmm");
    if !dir.exists() {
        eprintln!("skipping: {} is absent", dir.display());
        return None;
    }
    let nums =
        |f: &str| -> Vec<f64> { std::fs::read_to_string(dir.join(f)).unwrap().split_whitespace().map(|v| v.parse().unwrap()).collect() };
    let mut demos = vec![];
    for m in 1..=4 {
        let v = nums(&format!("Data0{m}.txt"));
        assert_eq!(v.len() % 3, 0);
        let n = v.len() / 3;
        let par = nums(&format!("Param0{m}.txt"));
        assert_eq!(par.len(), 2 * 4 * 3);
        let (mut a, mut b) = (vec![], vec![]);
        for _ in 0..n {
            for j in 0..2 {
                let f = &par[j * 12..(j + 1) * 12];
                a.extend_from_slice(&f[3..12]);
                b.extend_from_slice(&f[0..3]);
            }
        }
        let t: Vec<f64> = (0..n).map(|i| v[i * 3]).collect();
        let mut one = TaskData::new(3, 2);
        one.push_demo(&format!("Data0{m}"), &t, &v, &a, &b, None).unwrap();
        demos.push(one);
    }
    Some(demos)
}

/// Demonstrations joined into one TaskData, in order.
pub fn joined(demos: &[&TaskData]) -> TaskData {
    let mut all = TaskData::new(demos[0].dim, demos[0].frames);
    for d in demos {
        all.append((*d).clone()).unwrap();
    }
    all
}
