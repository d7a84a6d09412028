//! One policy step allocates nothing: a counting global allocator around many steps.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    // Counted per thread, so tests running beside this one do not add to it.
    static MINE: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}
fn count() {
    ALLOCS.fetch_add(1, Ordering::Relaxed);
    let _ = MINE.try_with(|c| c.set(c.get() + 1));
}
fn mine() -> usize {
    MINE.with(|c| c.get())
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

mod common;
use common::*;
use supple_tpgmm::policy::{Policy, PolicyConfig};
use supple_tpgmm::{fit, FitOptions, StiffnessSet};

#[test]
fn a_policy_step_allocates_nothing() {
    let (data, _) = sample(9, 2, 5, 3, 100, 1);
    let mut m = fit(&data, &FitOptions { components: 5, max_iter: 10, threads: 1, ..Default::default() }, |_, _| {}).unwrap().model;
    m.stiffness = Some(StiffnessSet { estimator: "t".into(), matrices: vec![[500.0, 0.0, 0.0, 0.0, 500.0, 0.0, 0.0, 0.0, 500.0]; 5] });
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
