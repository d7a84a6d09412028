//! TP-GMR against an independent implementation written here from the equations (the
//! product of Eq. (1) and Gaussian mixture regression with nalgebra's dense inverses), on
//! random models and on the PbDlib demonstrations: each demonstration retrieved from the
//! model learnt on the other three, and a frame moved by d moving the retrieved
//! trajectory near that frame by d. A step allocates nothing; bad input is refused.

mod common;
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use supple_tpgmm::gmr::{retrieve, Gmr};
use supple_tpgmm::{fit, FitOptions, Init, TaskData, TpGmm};

#[global_allocator]
static A: supple_testing::Counting = supple_testing::Counting;

/// The reference: (mean, cov) of the outputs at x_in, from the equations.
fn reference(model: &TpGmm, a: &[f64], b: &[f64], inputs: &[usize], x_in: &[f64]) -> (DVector<f64>, DMatrix<f64>) {
    let (k, d, p) = (model.components, model.dim, model.frames);
    let outputs: Vec<usize> = (0..d).filter(|c| !inputs.contains(c)).collect();
    let (ni, no) = (inputs.len(), outputs.len());
    let mut h = vec![];
    let mut means = vec![];
    let mut covs = vec![];
    for i in 0..k {
        let mut lam = DMatrix::zeros(d, d);
        let mut eta = DVector::zeros(d);
        for j in 0..p {
            let aj = DMatrix::from_row_slice(d, d, &a[j * d * d..(j + 1) * d * d]);
            let bj = DVector::from_row_slice(&b[j * d..(j + 1) * d]);
            let s = &aj * DMatrix::from_row_slice(d, d, model.sigma(i, j)) * aj.transpose();
            let m = &aj * DVector::from_row_slice(model.mu(i, j)) + bj;
            let prec = s.try_inverse().unwrap();
            eta += &prec * m;
            lam += prec;
        }
        let sig = lam.try_inverse().unwrap();
        let mu = &sig * eta;
        let sub = |rows: &[usize], cols: &[usize]| DMatrix::from_fn(rows.len(), cols.len(), |r, c| sig[(rows[r], cols[c])]);
        let (sii, soi, soo) = (sub(inputs, inputs), sub(&outputs, inputs), sub(&outputs, &outputs));
        let mi = DVector::from_fn(ni, |r, _| mu[inputs[r]]);
        let mo = DVector::from_fn(no, |r, _| mu[outputs[r]]);
        let x = DVector::from_row_slice(x_in);
        let inv = sii.clone().try_inverse().unwrap();
        let dx = &x - &mi;
        let pdf = (-0.5 * (dx.transpose() * &inv * &dx)[(0, 0)]).exp()
            / ((2.0 * std::f64::consts::PI).powi(ni as i32) * sii.determinant()).sqrt();
        h.push(model.priors[i] * pdf);
        means.push(&mo + &soi * &inv * &dx);
        covs.push(&soo - &soi * &inv * soi.transpose());
    }
    let total: f64 = h.iter().sum();
    let mut mean = DVector::zeros(no);
    for i in 0..k {
        mean += &means[i] * (h[i] / total);
    }
    let mut cov = DMatrix::zeros(no, no);
    for i in 0..k {
        cov += (&covs[i] + &means[i] * means[i].transpose()) * (h[i] / total);
    }
    cov -= &mean * mean.transpose();
    (mean, cov)
}

fn random_spd(d: usize, r: &mut Pcg64) -> Vec<f64> {
    let a = DMatrix::from_fn(d, d, |_, _| r.random_range(-1.0..1.0));
    let s = &a * a.transpose() + DMatrix::identity(d, d) * 0.3;
    (0..d * d).map(|n| s[(n / d, n % d)]).collect()
}

fn random_model(k: usize, p: usize, d: usize, seed: u64) -> TpGmm {
    let mut r = Pcg64::seed_from_u64(seed);
    let (variables, frame_names, position) = TpGmm::default_names(d, p);
    let mut priors: Vec<f64> = (0..k).map(|_| r.random_range(0.2..1.0)).collect();
    let total: f64 = priors.iter().sum();
    priors.iter_mut().for_each(|v| *v /= total);
    TpGmm {
        dim: d,
        frames: p,
        components: k,
        priors,
        mu: (0..k * p * d).map(|_| r.random_range(-2.0..2.0)).collect(),
        sigma: (0..k * p).flat_map(|_| random_spd(d, &mut r)).collect(),
        variables,
        frame_names,
        position,
        stiffness: None,
        training: None,
    }
}

fn random_frames(p: usize, d: usize, r: &mut Pcg64) -> (Vec<f64>, Vec<f64>) {
    let mut a = vec![];
    for _ in 0..p {
        let m = DMatrix::from_fn(d, d, |i, j| if i == j { 1.0 } else { 0.0 } + r.random_range(-0.4..0.4));
        a.extend((0..d * d).map(|n| m[(n / d, n % d)]));
    }
    (a, (0..p * d).map(|_| r.random_range(-1.0..1.0)).collect())
}

#[test]
fn the_regression_matches_the_equations_written_out() {
    let mut r = Pcg64::seed_from_u64(3);
    for (k, p, d, inputs) in [(3, 2, 4, vec![0]), (5, 2, 9, vec![0]), (2, 3, 5, vec![1, 3]), (4, 1, 3, vec![2])] {
        let model = random_model(k, p, d, 10 + k as u64);
        let mut g = Gmr::new(&model, &inputs).unwrap();
        for _ in 0..5 {
            let (a, b) = random_frames(p, d, &mut r);
            g.set_frames(&a, &b).unwrap();
            for _ in 0..5 {
                let x: Vec<f64> = inputs.iter().map(|_| r.random_range(-1.5..1.5)).collect();
                g.step(&x).unwrap();
                let (mean, cov) = reference(&model, &a, &b, &inputs, &x);
                let scale = 1.0 + mean.amax() + cov.amax();
                for (got, want) in g.mean().iter().zip(mean.iter()) {
                    assert!((got - want).abs() < 1e-8 * scale, "K {k} P {p} D {d}: mean {got} against {want}");
                }
                for (n, got) in g.cov().iter().enumerate() {
                    let want = cov[(n / mean.len(), n % mean.len())];
                    assert!((got - want).abs() < 1e-8 * scale, "K {k} P {p} D {d}: cov {got} against {want}");
                }
                let h: f64 = g.activations().iter().sum();
                assert!((h - 1.0).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn a_step_allocates_nothing_and_bad_input_is_refused() {
    let model = random_model(5, 2, 9, 1);
    let mut g = Gmr::new(&model, &[0]).unwrap();
    let mut r = Pcg64::seed_from_u64(9);
    let (a, b) = random_frames(2, 9, &mut r);
    assert!(g.step(&[0.0]).unwrap_err().0.contains("no frames set"));
    let before = supple_testing::allocations_on_this_thread();
    g.set_frames(&a, &b).unwrap();
    for n in 0..1000 {
        g.step(&[n as f64 * 1e-3]).unwrap();
    }
    assert_eq!(supple_testing::allocations_on_this_thread() - before, 0, "set_frames and 1000 steps allocated");
    assert!(g.step(&[f64::NAN]).unwrap_err().0.contains("NaN"));
    assert!(g.step(&[0.0, 1.0]).unwrap_err().0.contains("1 input variable"));
    assert!(g.set_frames(&a[..10], &b).unwrap_err().0.contains("P = 2 frames of D = 9"));
    let mut bad = a.clone();
    bad[3] = f64::INFINITY;
    assert!(g.set_frames(&bad, &b).unwrap_err().0.contains("NaN or an infinity"));
    // a frame that does not change the refused step's state: the next good one works
    g.set_frames(&a, &b).unwrap();
    g.step(&[0.1]).unwrap();
    let e = Gmr::new(&model, &[9]).err().unwrap();
    assert!(e.0.contains("out of range") && e.0.contains("D = 9"), "{e}");
    assert!(Gmr::new(&model, &[]).err().unwrap().0.contains("no input variable"));
    assert!(Gmr::new(&model, &[1, 1]).err().unwrap().0.contains("named twice"));
    assert!(Gmr::new(&model, &(0..9).collect::<Vec<_>>()).err().unwrap().0.contains("at least one output"));
    let small = TaskData::new(3, 2);
    assert!(retrieve(&model, &[0], &small).unwrap_err().0.contains("D = 3 and P = 2; the model has D = 9"));
}

use common::{joined, pbdlib_demos as pbdlib};

#[test]
fn each_pbdlib_demonstration_is_retrieved_from_the_model_of_the_others() {
    let Some(demos) = pbdlib() else { return };
    let mut errors = vec![];
    for left in 0..4 {
        let others: Vec<&TaskData> = (0..4).filter(|&m| m != left).map(|m| &demos[m]).collect();
        let f = fit(
            &joined(&others),
            &FitOptions { components: 3, reg: 1e-4, tol: 1e-6, init: Init::Time, seed: 0, ..Default::default() },
            |_, _| {},
        )
        .unwrap();
        let target = &demos[left];
        let got = retrieve(&f.model, &[0], target).unwrap();
        assert_eq!(got.outputs, [1, 2]);
        // against the reference at every tenth step
        for n in (0..target.len()).step_by(10) {
            let (ta, tb) = target.frames_at(n);
            let (mean, _) = reference(&f.model, ta, tb, &[0], &[target.t[n]]);
            assert!((got.mean[n * 2] - mean[0]).abs() < 1e-8 && (got.mean[n * 2 + 1] - mean[1]).abs() < 1e-8);
        }
        // the error of the retrieval against the demonstration it never saw
        let n = target.len();
        let rms = ((0..n)
            .map(|s| (got.mean[s * 2] - target.xi[s * 3 + 1]).powi(2) + (got.mean[s * 2 + 1] - target.xi[s * 3 + 2]).powi(2))
            .sum::<f64>()
            / n as f64)
            .sqrt();
        let extent = {
            let xs: Vec<f64> = (0..n).map(|s| target.xi[s * 3 + 1]).collect();
            let ys: Vec<f64> = (0..n).map(|s| target.xi[s * 3 + 2]).collect();
            let span = |v: &[f64]| v.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - v.iter().cloned().fold(f64::INFINITY, f64::min);
            span(&xs).hypot(span(&ys))
        };
        // against a predictor that ignores the frames: the mean of the other three
        // demonstrations at the same step, in the base frame
        let naive = ((0..n)
            .map(|s| {
                let (mx, my) = others.iter().fold((0.0, 0.0), |(x, y), o| (x + o.xi[s * 3 + 1] / 3.0, y + o.xi[s * 3 + 2] / 3.0));
                (mx - target.xi[s * 3 + 1]).powi(2) + (my - target.xi[s * 3 + 2]).powi(2)
            })
            .sum::<f64>()
            / n as f64)
            .sqrt();
        // and the model of all four, this demonstration among them
        let all: Vec<&TaskData> = demos.iter().collect();
        let f4 = fit(
            &joined(&all),
            &FitOptions { components: 3, reg: 1e-4, tol: 1e-6, init: Init::Time, seed: 0, ..Default::default() },
            |_, _| {},
        )
        .unwrap();
        let seen = retrieve(&f4.model, &[0], target).unwrap();
        let rms_seen = ((0..n)
            .map(|s| (seen.mean[s * 2] - target.xi[s * 3 + 1]).powi(2) + (seen.mean[s * 2 + 1] - target.xi[s * 3 + 2]).powi(2))
            .sum::<f64>()
            / n as f64)
            .sqrt();
        eprintln!(
            "PbDlib demonstration {} (extent {extent:.2}): RMS error {rms:.3} from the model of the other three, {rms_seen:.3} from the model of all four; the frame-blind mean of the others {naive:.3}",
            left + 1
        );
        errors.push((rms, naive, rms_seen));
    }
    for (m, (rms, naive, seen)) in errors.iter().enumerate() {
        assert!(rms < naive, "demonstration {}: TP-GMR's RMS {rms} is no better than the frame-blind mean's {naive}", m + 1);
        assert!(
            seen <= rms,
            "demonstration {}: the model that saw it retrieves it worse ({seen}) than the one that did not ({rms})",
            m + 1
        );
    }
}

#[test]
fn a_frame_moved_by_d_moves_the_retrieval_near_it_by_d() {
    let Some(demos) = pbdlib() else { return };
    let all: Vec<&TaskData> = demos.iter().collect();
    let f =
        fit(&joined(&all), &FitOptions { components: 3, reg: 1e-4, tol: 1e-6, init: Init::Time, seed: 0, ..Default::default() }, |_, _| {})
            .unwrap();
    let base = &demos[0];
    let moved = {
        let mut m = base.clone();
        // frame 2 (the end's) moved by d in (x1, x2); time stays (every stored frame set)
        for s in 0..m.frame_sets() {
            m.frame_b[s * 6 + 4] += 1.5;
            m.frame_b[s * 6 + 5] -= 2.0;
        }
        m
    };
    let (r0, r1) = (retrieve(&f.model, &[0], base).unwrap(), retrieve(&f.model, &[0], &moved).unwrap());
    let n = base.len();
    let shift = |s: usize| (r1.mean[s * 2] - r0.mean[s * 2], r1.mean[s * 2 + 1] - r0.mean[s * 2 + 1]);
    let (ex, ey) = shift(n - 1);
    let (sx, sy) = shift(0);
    eprintln!("frame 2 moved by (1.5, -2.0): the end moved by ({ex:.3}, {ey:.3}), the start by ({sx:.3}, {sy:.3})");
    assert!((ex - 1.5).abs() < 0.1 && (ey + 2.0).abs() < 0.1, "the end follows its frame: ({ex}, {ey})");
    assert!(sx.hypot(sy) < 0.25, "the start stays with its frame: ({sx}, {sy})");
}

#[test]
fn the_tpgmr_node_retrieves_the_position_for_the_current_frame() {
    use supple_msgs::{MsgType, PoseStamped, Time};
    use supple_plugin_api::{NodeContext, Params, Plugin, StepIo};
    // a model of (t, x, y, z) under the base and a moving frame
    let mut model = random_model(3, 2, 4, 77);
    model.variables = vec!["t".into(), "x".into(), "y".into(), "z".into()];
    model.position = vec![1, 2, 3];
    let dir = supple_testing::Scratch::new("tpgmr", "pose");
    model.save(&dir.join("m.ron")).unwrap();
    let mut plugins: Vec<Box<dyn Plugin>> = vec![];
    supple_tpgmm::register(|p| plugins.push(p));
    let plugin = plugins.into_iter().find(|p| p.info().name == "tpgmr").expect("tpgmr is registered");
    let params = Params::from_ron("(model: \"m.ron\", frames: [(\"frame_0\", Fixed), (\"frame_1\", Pose)], start_s: 0.5)");
    let ports = plugin.ports(&params).unwrap();
    assert_eq!(ports.inputs.iter().map(|p| p.name.as_str()).collect::<Vec<_>>(), ["frame_frame_1"]);
    assert_eq!(ports.outputs[0].ty, MsgType::PoseWithCovarianceStamped);
    let mut ctx = NodeContext::for_test("gmr");
    ctx.base_dir = dir.to_path_buf();
    let mut node = plugin.create_node(&params, &ctx).unwrap();
    let mut io = supple_testing::Io::outputs(&[MsgType::PoseWithCovarianceStamped]);
    io.inputs = vec![None];
    io.fresh = vec![false];
    // no frame yet: nothing written, counted
    node.step(&mut StepIo::new(Time::from_nanos(0), 0, &mut io)).unwrap();
    assert!(!io.written[0]);
    let q = nalgebra::UnitQuaternion::from_euler_angles(0.3, -0.2, 0.9);
    let frame = PoseStamped {
        pose: supple_msgs::Pose {
            position: supple_msgs::Point { x: 0.4, y: -0.1, z: 0.7 },
            orientation: supple_msgs::Quaternion { x: q.i, y: q.j, z: q.k, w: q.w },
        },
        ..Default::default()
    };
    io.inputs = vec![Some(supple_msgs::Msg::PoseStamped(frame))];
    io.fresh = vec![true];
    io.clear_written();
    node.step(&mut StepIo::new(Time::from_nanos(250_000_000), 1, &mut io)).unwrap();
    assert!(io.written[0]);
    let Some(supple_msgs::Msg::PoseWithCovarianceStamped(out)) = io.outputs.first() else { panic!() };
    // the reference: A = I with R on (x, y, z), b = p there, time left alone; t = 0.25 + 0.5
    let r = q.to_rotation_matrix();
    let mut a = vec![0.0; 2 * 16];
    for j in 0..2 {
        for d in 0..4 {
            a[j * 16 + d * 4 + d] = 1.0;
        }
    }
    for rr in 0..3 {
        for cc in 0..3 {
            a[16 + (rr + 1) * 4 + cc + 1] = r[(rr, cc)];
        }
    }
    let b = vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.4, -0.1, 0.7];
    let (mean, cov) = reference(&model, &a, &b, &[0], &[0.75]);
    let p = out.pose.position;
    assert!((p.x - mean[0]).abs() < 1e-9 && (p.y - mean[1]).abs() < 1e-9 && (p.z - mean[2]).abs() < 1e-9, "{p:?} against {mean:?}");
    for rr in 0..3 {
        for cc in 0..3 {
            assert!((out.covariance[rr * 6 + cc] - cov[(rr, cc)]).abs() < 1e-9);
        }
        assert_eq!(out.covariance[(rr + 3) * 6 + rr + 3], 0.0, "the rotation is not modelled");
    }
    assert_eq!(node.counters(), vec![("no_frames".to_string(), 1), ("no_input".to_string(), 0)]);
    // a model without time, and frames named otherwise, are refused saying so
    let mut timeless = model.clone();
    timeless.variables = vec!["a".into(), "x".into(), "y".into(), "z".into()];
    timeless.save(&dir.join("timeless.ron")).unwrap();
    let e = plugin
        .create_node(&Params::from_ron("(model: \"timeless.ron\", frames: [(\"frame_0\", Fixed), (\"frame_1\", Pose)])"), &ctx)
        .err()
        .unwrap();
    assert!(e.message.contains("no variable `t`") && e.message.contains("a, x, y, z"), "{}", e.message);
    let e = plugin.create_node(&Params::from_ron("(model: \"m.ron\", frames: [(\"frame_0\", Fixed)])"), &ctx).err().unwrap();
    assert!(e.message.contains("the model has 2 frames"), "{}", e.message);
}

#[test]
fn the_tpgmr_node_conditions_on_the_wrench() {
    use supple_msgs::{Msg, MsgType, Time, WrenchStamped};
    use supple_plugin_api::{NodeContext, Params, Plugin, StepIo};
    // a model of (t, x, y, z, fx, fy, fz, tx, ty, tz) under two fixed frames
    let mut model = random_model(3, 2, 10, 91);
    model.variables = ["t", "x", "y", "z", "fx", "fy", "fz", "tx", "ty", "tz"].iter().map(|v| v.to_string()).collect();
    model.position = vec![1, 2, 3];
    let dir = supple_testing::Scratch::new("tpgmr", "wrench");
    model.save(&dir.join("m.ron")).unwrap();
    let mut plugins: Vec<Box<dyn Plugin>> = vec![];
    supple_tpgmm::register(|p| plugins.push(p));
    let plugin = plugins.into_iter().find(|p| p.info().name == "tpgmr").unwrap();
    let mut ctx = NodeContext::for_test("gmr");
    ctx.base_dir = dir.to_path_buf();
    let w = WrenchStamped {
        wrench: supple_msgs::Wrench {
            force: supple_msgs::Vector3 { x: 3.0, y: -1.5, z: 8.0 },
            torque: supple_msgs::Vector3 { x: 0.2, y: 0.1, z: -0.3 },
        },
        ..Default::default()
    };
    let a: Vec<f64> = (0..2).flat_map(|_| (0..100).map(|e| if e / 10 == e % 10 { 1.0 } else { 0.0 })).collect();
    let b = vec![0.0; 20];
    for (inputs, idx, x_in) in [
        ("[Wrench]", vec![4, 5, 6, 7, 8, 9], vec![3.0, -1.5, 8.0, 0.2, 0.1, -0.3]),
        ("[Time, Wrench]", vec![0, 4, 5, 6, 7, 8, 9], vec![1.25, 3.0, -1.5, 8.0, 0.2, 0.1, -0.3]),
    ] {
        let params = Params::from_ron(format!(
            "(model: \"m.ron\", frames: [(\"frame_0\", Fixed), (\"frame_1\", Fixed)], inputs: {inputs}, start_s: 1.0)"
        ));
        let ports = plugin.ports(&params).unwrap();
        assert_eq!(ports.inputs.iter().map(|p| (p.name.as_str(), p.ty)).collect::<Vec<_>>(), [("wrench", MsgType::WrenchStamped)]);
        let mut node = plugin.create_node(&params, &ctx).unwrap();
        let mut io = supple_testing::Io::outputs(&[MsgType::PoseWithCovarianceStamped]);
        // no wrench yet: nothing written, counted
        io.inputs = vec![None];
        io.fresh = vec![false];
        node.step(&mut StepIo::new(Time::from_nanos(250_000_000), 0, &mut io)).unwrap();
        assert!(!io.written[0], "{inputs}");
        // a wrench that is not finite is not conditioned on
        let mut bad = w.clone();
        bad.wrench.force.y = f64::NAN;
        io.inputs = vec![Some(Msg::WrenchStamped(bad))];
        io.fresh = vec![true];
        node.step(&mut StepIo::new(Time::from_nanos(250_000_000), 1, &mut io)).unwrap();
        assert!(!io.written[0], "{inputs}");
        io.inputs = vec![Some(Msg::WrenchStamped(w.clone()))];
        node.step(&mut StepIo::new(Time::from_nanos(250_000_000), 2, &mut io)).unwrap();
        assert!(io.written[0], "{inputs}");
        let Some(Msg::PoseWithCovarianceStamped(out)) = io.outputs.first() else { panic!() };
        // the reference conditions the product on the same variables; the position is its
        // outputs' first three (time, where it is not an input, comes before them)
        let (mean, cov) = reference(&model, &a, &b, &idx, &x_in);
        let o = if idx.contains(&0) { 0 } else { 1 };
        let p = out.pose.position;
        assert!(
            (p.x - mean[o]).abs() < 1e-9 && (p.y - mean[o + 1]).abs() < 1e-9 && (p.z - mean[o + 2]).abs() < 1e-9,
            "{inputs}: {p:?} against {mean:?}"
        );
        for rr in 0..3 {
            for cc in 0..3 {
                assert!((out.covariance[rr * 6 + cc] - cov[(o + rr, o + cc)]).abs() < 1e-9, "{inputs}");
            }
        }
        assert_eq!(node.counters(), vec![("no_frames".to_string(), 0), ("no_input".to_string(), 2)], "{inputs}");
    }
    // a model without force and torque, and bad inputs lists, are refused saying so
    let mut small = random_model(2, 2, 4, 5);
    small.variables = vec!["t".into(), "x".into(), "y".into(), "z".into()];
    small.position = vec![1, 2, 3];
    small.save(&dir.join("small.ron")).unwrap();
    let e = plugin
        .create_node(
            &Params::from_ron("(model: \"small.ron\", frames: [(\"frame_0\", Fixed), (\"frame_1\", Fixed)], inputs: [Wrench])"),
            &ctx,
        )
        .err()
        .unwrap();
    assert!(e.message.contains("no force and torque"), "{}", e.message);
    for (inputs, expect) in [("[]", "inputs is empty"), ("[Wrench, Wrench]", "at most once"), ("[Force]", "Force")] {
        let params =
            Params::from_ron(format!("(model: \"m.ron\", frames: [(\"frame_0\", Fixed), (\"frame_1\", Fixed)], inputs: {inputs})"));
        let e = plugin.ports(&params).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.contains(expect), "{inputs}: {e}");
    }
}
