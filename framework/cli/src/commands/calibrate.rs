//! `supple calibrate mocap`: the transform from the motion-capture frame to the robot's
//! base, from one recording of a marker held by the arm at several poses: the arm's tool
//! pose and the marker's mocap pose (an optitrack source with `calibration: Identity`).
//! Where the arm held still, the pair of positions is a station; the rigid fit over the
//! stations is the calibration.

use super::{EXIT_FAILURE, EXIT_INVALID, EXIT_OK};
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use std::path::PathBuf;
use supple_msgs::Msg;
use supple_optitrack::calibration::{rigid_fit, Calibration};

/// The flags.
#[derive(clap::Args, Debug)]
pub(super) struct MocapFlags {
    /// The recording (MCAP).
    recording: PathBuf,
    /// The arm's tool pose (PoseStamped, base frame).
    #[arg(long, default_value = "/lwr/tool")]
    tool_topic: String,
    /// The marker's pose in the mocap frame (PoseStamped).
    #[arg(long, default_value = "/mocap/marker")]
    body_topic: String,
    /// Where the marker sits in the tool frame, m: x,y,z.
    #[arg(long, value_delimiter = ',', num_args = 3, default_value = "0,0,0")]
    marker_in_tool: Vec<f64>,
    /// A station: the tool within this of where it stopped, m ...
    #[arg(long, default_value_t = 0.002)]
    still_m: f64,
    /// ... for at least this long, s.
    #[arg(long, default_value_t = 0.5)]
    still_s: f64,
    /// Pair a mocap sample with the tool sample nearest in time, within this, s.
    #[arg(long, default_value_t = 0.01)]
    max_dt: f64,
    /// The calibration file to write (RON), for the optitrack source's `File(..)`.
    #[arg(long, default_value = "mocap_calibration.ron")]
    out: PathBuf,
}

fn iso(m: &Msg) -> Option<(i64, Isometry3<f64>)> {
    let Msg::PoseStamped(p) = m else { return None };
    let (t, q) = (&p.pose.position, &p.pose.orientation);
    let q = Quaternion::new(q.w, q.x, q.y, q.z);
    if !(q.norm() > 0.5) || ![t.x, t.y, t.z].iter().all(|v| v.is_finite()) {
        return None;
    }
    Some((p.header.stamp.as_nanos(), Isometry3::from_parts(Translation3::new(t.x, t.y, t.z), UnitQuaternion::from_quaternion(q))))
}

/// The stations: runs of time-matched pairs over which the tool stayed within `still_m`
/// for `still_s`; each the mean of its pairs (mocap point, base point).
fn stations(tool: &[(i64, Vector3<f64>)], body: &[(i64, Vector3<f64>)], f: &MocapFlags) -> Vec<(Vector3<f64>, Vector3<f64>, usize)> {
    let mut pairs = Vec::new();
    for (t, a) in body {
        let i = tool.partition_point(|(s, _)| s < t);
        let near = [i.checked_sub(1), Some(i)].into_iter().flatten().filter_map(|j| tool.get(j)).min_by_key(|(s, _)| (s - t).abs());
        if let Some((s, b)) = near {
            if ((s - t).abs() as f64) * 1e-9 <= f.max_dt {
                pairs.push((*t, *a, *b));
            }
        }
    }
    let mut out = Vec::new();
    let mut run: Vec<(i64, Vector3<f64>, Vector3<f64>)> = Vec::new();
    let close = |run: &mut Vec<(i64, Vector3<f64>, Vector3<f64>)>, out: &mut Vec<_>| {
        if let (Some(first), Some(last)) = (run.first(), run.last()) {
            if (last.0 - first.0) as f64 * 1e-9 >= f.still_s {
                let n = run.len() as f64;
                let a = run.iter().map(|p| p.1).sum::<Vector3<f64>>() / n;
                let b = run.iter().map(|p| p.2).sum::<Vector3<f64>>() / n;
                out.push((a, b, run.len()));
            }
        }
        run.clear();
    };
    for p in pairs {
        if run.first().is_some_and(|f0| (p.2 - f0.2).norm() > f.still_m) {
            close(&mut run, &mut out);
        }
        run.push(p);
    }
    close(&mut run, &mut out);
    out
}

pub(super) fn cmd_calibrate_mocap(f: MocapFlags) -> i32 {
    if !(f.still_m > 0.0 && f.still_s > 0.0 && f.max_dt > 0.0 && f.marker_in_tool.iter().all(|v| v.is_finite())) {
        eprintln!("error: --still-m, --still-s and --max-dt must be > 0, --marker-in-tool finite");
        return EXIT_INVALID;
    }
    let rec = match supple_recording::read_recording(&f.recording) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_INVALID;
        }
    };
    let marker = Point3::new(f.marker_in_tool[0], f.marker_in_tool[1], f.marker_in_tool[2]);
    let series = |topic: &str, at: Option<Point3<f64>>| -> Result<Vec<(i64, Vector3<f64>)>, String> {
        let i = rec.topic(topic).ok_or_else(|| format!("{}: no topic {topic}", f.recording.display()))?;
        let mut v: Vec<(i64, Vector3<f64>)> =
            rec.of_topic(i).filter_map(|(_, m)| iso(m)).map(|(t, p)| (t, at.map_or(p.translation.vector, |m| (p * m).coords))).collect();
        v.sort_by_key(|(t, _)| *t);
        if v.is_empty() {
            return Err(format!("{}: {topic} holds no pose", f.recording.display()));
        }
        Ok(v)
    };
    let (tool, body) = match (series(&f.tool_topic, Some(marker)), series(&f.body_topic, None)) {
        (Ok(t), Ok(b)) => (t, b),
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("error: {e}");
            return EXIT_INVALID;
        }
    };
    let st = stations(&tool, &body, &f);
    println!("{} stations where the arm held still for {} s (within {} mm)", st.len(), f.still_s, f.still_m * 1e3);
    let pairs: Vec<_> = st.iter().map(|(a, b, _)| (*a, *b)).collect();
    let fit = match rigid_fit(&pairs) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_INVALID;
        }
    };
    for (k, ((a, b, n), r)) in st.iter().zip(&fit.residuals).enumerate() {
        println!(
            "  station {k}: mocap [{:.4}, {:.4}, {:.4}] → base [{:.4}, {:.4}, {:.4}] m ({n} samples): residual {:.2} mm",
            a.x,
            a.y,
            a.z,
            b.x,
            b.y,
            b.z,
            r * 1e3
        );
    }
    let mut c = Calibration::from_isometry(&fit.transform);
    c.rms_residual_m = Some(fit.rms());
    c.pairs = Some(st.len());
    let t = fit.transform.translation.vector;
    let (r, p, y) = fit.transform.rotation.euler_angles();
    println!(
        "mocap → base: translation [{:.4}, {:.4}, {:.4}] m, rotation roll {:.2}° pitch {:.2}° yaw {:.2}°; RMS residual {:.2} mm",
        t.x,
        t.y,
        t.z,
        r.to_degrees(),
        p.to_degrees(),
        y.to_degrees(),
        fit.rms() * 1e3
    );
    match supple_plugin_api::fs::write_atomic(&f.out, c.to_ron().as_bytes()) {
        Ok(()) => {
            println!("wrote {} (optitrack: calibration: File({:?}))", f.out.display(), f.out.display().to_string());
            EXIT_OK
        }
        Err(e) => {
            eprintln!("error: {e}");
            EXIT_FAILURE
        }
    }
}
