//! One policy step allocates nothing: a counting global allocator around many steps.

#[global_allocator]
static A: supple_testing::Counting = supple_testing::Counting;
use supple_testing::allocations_on_this_thread as mine;

mod common;
use common::*;
use supple_tpgmm::policy::{Policy, PolicyConfig};
use supple_tpgmm::{fit, FitOptions, StiffnessSet};

#[test]
fn a_policy_step_allocates_nothing() {
    let (data, _) = sample(9, 2, 5, 3, 100, 1);
    let mut m = fit(&data, &FitOptions { components: 5, max_iter: 10, threads: 1, ..Default::default() }, |_, _| {}).unwrap().model;
    m.stiffness =
        Some(StiffnessSet { estimator: "t".into(), matrices: vec![[500.0, 0.0, 0.0, 0.0, 500.0, 0.0, 0.0, 0.0, 500.0]; 5], made_by: None });
    let mut pol = Policy::new(&m, PolicyConfig::default()).unwrap();
    let mut r = rng(2);
    let inputs: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> = (0..100)
        .map(|_| {
            let frames: Vec<_> = (0..2).map(|_| random_frame(9, &mut r)).collect();
            let xi: Vec<f64> = (0..9).map(|_| normal(&mut r)).collect();
            let a = frames.iter().flat_map(|(aj, _)| aj.transpose().iter().copied().collect::<Vec<_>>()).collect();
            let b = frames.iter().flat_map(|(_, bj)| bj.iter().copied().collect::<Vec<_>>()).collect();
            (xi, a, b)
        })
        .collect();
    pol.step(&inputs[0].0, &inputs[0].1, &inputs[0].2).unwrap();
    let before = mine();
    let mut sum = 0.0;
    for (xi, a, b) in &inputs {
        sum += pol.step(xi, a, b).unwrap().stiffness[0];
    }
    // also the error paths
    let _ = pol.step(&[f64::NAN; 9], &inputs[0].1, &inputs[0].2);
    let after = mine();
    assert!(sum.is_finite());
    assert_eq!(after - before, 0, "allocations during 101 policy steps");
}
