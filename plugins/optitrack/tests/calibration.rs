//! The rigid fit behind `supple calibrate mocap` recovers a known transform from noisy
//! pairs, gives each pair's residual, and refuses what leaves the rotation undetermined.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use supple_optitrack::calibration::{rigid_fit, Calibration};

fn known() -> Isometry3<f64> {
    // Motive's Y up turned to the base's Z up, then a yaw and an offset of a real cell
    let r = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.63)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
    Isometry3::from_parts(Translation3::new(1.12, -0.48, 0.05), r)
}

#[test]
fn the_fit_recovers_a_known_transform_from_noisy_pairs() {
    let t = known();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
    let noise = Normal::new(0.0, 0.0005).unwrap(); // 0.5 mm, a marker's jitter
    let mut n = || Vector3::new(noise.sample(&mut rng), noise.sample(&mut rng), noise.sample(&mut rng));
    // 12 poses of the arm's tool in a 0.5 m box in front of it (base frame)
    let mut grid = rand_pcg::Pcg64Mcg::seed_from_u64(3);
    let u = rand_distr::Uniform::new(-0.25, 0.25).unwrap();
    let pairs: Vec<(Vector3<f64>, Vector3<f64>)> = (0..12)
        .map(|_| {
            let b = Vector3::new(0.5 + u.sample(&mut grid), u.sample(&mut grid), 0.4 + u.sample(&mut grid));
            let m = t.inverse() * Point3::from(b);
            (m.coords + n(), b + n())
        })
        .collect();
    let fit = rigid_fit(&pairs).unwrap();
    // 0.7 mm of noise a pair over 12 pairs spread some 0.15 m: the rotation within a few
    // milliradians; where it is used, in the workspace, the points within a millimetre (the
    // origin, 0.7 m from them, moves by the rotation's error times that lever)
    let dr = fit.transform.rotation.angle_to(&t.rotation);
    assert!(dr < 4e-3, "rotation {dr} rad off");
    let worst = pairs.iter().map(|(_, b)| (fit.transform * (t.inverse() * Point3::from(*b)) - Point3::from(*b)).norm()).fold(0.0, f64::max);
    assert!(worst < 1e-3, "a workspace point {worst} m off");
    let dt = (fit.transform.translation.vector - t.translation.vector).norm();
    assert!(dt < 4e-3, "translation {dt} m off");
    assert_eq!(fit.residuals.len(), 12);
    // √2 × 0.5 mm × √3 per pair expected, less the fit's share
    assert!(fit.rms() > 2e-4 && fit.rms() < 2e-3, "rms {}", fit.rms());
    // exact pairs: exact transform
    let exact: Vec<_> = pairs.iter().map(|(_, b)| ((t.inverse() * Point3::from(*b)).coords, *b)).collect();
    let f = rigid_fit(&exact).unwrap();
    assert!((f.transform.translation.vector - t.translation.vector).norm() < 1e-9 && f.rms() < 1e-9);
    // the file round-trips
    let mut c = Calibration::from_isometry(&fit.transform);
    c.rms_residual_m = Some(fit.rms());
    let back: Calibration = ron::from_str(&c.to_ron()).unwrap();
    assert!((back.isometry().unwrap().translation.vector - fit.transform.translation.vector).norm() < 1e-12);
    assert!(c.to_ron().contains("translation: ["), "written as a list: {}", c.to_ron());
}

#[test]
fn the_fit_refuses_too_few_or_collinear_pairs() {
    let p = |x: f64, y: f64, z: f64| Vector3::new(x, y, z);
    let e = rigid_fit(&[(p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0)), (p(1.0, 0.0, 0.0), p(2.0, 0.0, 0.0))]).unwrap_err();
    assert!(e.contains("at least 3"), "{e}");
    let line: Vec<_> = (0..6).map(|k| (p(0.1 * k as f64, 0.0, 0.0), p(0.0, 0.1 * k as f64, 0.0))).collect();
    let e = rigid_fit(&line).unwrap_err();
    assert!(e.contains("one line"), "{e}");
    let nan = [(p(f64::NAN, 0.0, 0.0), p(0.0, 0.0, 0.0)), (p(1.0, 0.0, 0.0), p(1.0, 0.0, 0.0)), (p(0.0, 1.0, 0.0), p(0.0, 1.0, 0.0))];
    assert!(rigid_fit(&nan).unwrap_err().contains("non-finite"));
    // a mirror image is no rotation: the fit still gives a proper rotation
    let mirrored: Vec<_> =
        [p(0.0, 0.0, 0.0), p(0.3, 0.0, 0.0), p(0.0, 0.3, 0.0), p(0.0, 0.0, 0.3)].iter().map(|a| (*a, p(a.x, a.y, -a.z))).collect();
    let f = rigid_fit(&mirrored).unwrap();
    assert!((f.transform.rotation.to_rotation_matrix().matrix().determinant() - 1.0).abs() < 1e-9);
}

#[test]
fn a_calibration_file_that_is_not_one_is_refused_with_its_name() {
    let dir = supple_testing::Scratch::new("calibration", "bad");
    let bad = dir.join("bad.ron");
    std::fs::write(&bad, "(translation: [0.0, 0.0], rotation: [0.0, 0.0, 0.0, 1.0])").unwrap();
    let e = Calibration::read(&bad).unwrap_err();
    assert!(e.contains("bad.ron") && e.contains("3 numbers"), "{e}");
    let big = dir.join("big.ron");
    std::fs::write(&big, vec![b' '; 100_000]).unwrap();
    assert!(Calibration::read(&big).unwrap_err().contains("not a calibration"));
    let nan = dir.join("nan.ron");
    std::fs::write(&nan, "(translation: [0.0, 0.0, 0.0], rotation: [0.0, 0.0, 0.0, 2.0])").unwrap();
    assert!(Calibration::read(&nan).unwrap_err().contains("norm"));
}

/// Two holds of 1 s with a move between, sampled at 100 Hz: two stations, each the mean of
/// its pairs; a hold shorter than `still_s` is none, and a mocap sample with no tool sample
/// within `max_dt` pairs with nothing.
#[test]
fn stations_are_where_the_tool_held_still_long_enough() {
    use nalgebra::Vector3;
    use supple_optitrack::calibration::{stations, StillRule};
    let ns = |t: f64| (t * 1e9).round() as i64;
    let at = |t: f64| -> Vector3<f64> {
        match t {
            t if t < 1.0 => Vector3::new(0.1, 0.0, 0.0),
            t if t < 1.5 => Vector3::new(0.1 + (t - 1.0) * 0.4, 0.0, 0.0), // moving 0.4 m/s
            t if t < 2.5 => Vector3::new(0.3, 0.2, 0.0),
            t if t < 2.8 => Vector3::new(0.3, 0.2 + (t - 2.5), 0.0),
            _ => Vector3::new(0.3, 0.5, 0.1), // held 0.2 s only
        }
    };
    let tool: Vec<(i64, Vector3<f64>)> = (0..300).map(|k| k as f64 * 0.01).map(|t| (ns(t), at(t))).collect();
    // the marker as the mocap sees it: 1 m off along z, its samples 2 ms after the tool's
    let body: Vec<(i64, Vector3<f64>)> =
        tool.iter().map(|(t, p)| (t + 2_000_000, p + Vector3::new(0.0, 0.0, 1.0))).chain([(ns(5.0), Vector3::zeros())]).collect();
    let rule = StillRule { still_m: 0.002, still_s: 0.5, max_dt: 0.01 };
    let st = stations(&tool, &body, rule);
    assert_eq!(st.len(), 2, "{st:?}");
    for (s, base) in st.iter().zip([Vector3::new(0.1, 0.0, 0.0), Vector3::new(0.3, 0.2, 0.0)]) {
        assert!((s.base - base).norm() < 1e-12, "{s:?}");
        assert!((s.mocap - base - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-12, "{s:?}");
        assert!((95..=101).contains(&s.samples), "{s:?}");
    }
    // a longer hold is wanted: none of them is a station
    assert!(stations(&tool, &body, StillRule { still_s: 1.5, ..rule }).is_empty());
    // the mocap's samples 5 ms from the tool's, 1 ms allowed: no pair, no station
    let late: Vec<_> = tool.iter().map(|(t, p)| (t + 5_000_000, *p)).collect();
    assert!(stations(&tool, &late, StillRule { max_dt: 0.001, ..rule }).is_empty());
}
