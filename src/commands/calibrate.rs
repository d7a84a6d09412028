//! `supple calibrate mocap`: the transform from the motion-capture frame to the robot's
//! base, from one recording of a marker held by the arm at several poses: the arm's tool
//! pose and the marker's mocap pose (an optitrack source with `calibration: Identity`).
//! Where the arm held still, the pair of positions is a station; the rigid fit over the
//! stations is the calibration.

use super::{EXIT_FAILURE, EXIT_INVALID, EXIT_OK};
use nalgebra::{Point3, Vector3};
use std::path::PathBuf;
use supple_msgs::Msg;
use supple_optitrack::calibration::{rigid_fit, stamped_pose, stations, Calibration, StillRule};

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
        let mut v: Vec<(i64, Vector3<f64>)> = rec
            .of_topic(i)
            .filter_map(|(_, m)| if let Msg::PoseStamped(p) = m { stamped_pose(p) } else { None })
            .map(|(t, p)| (t, at.map_or(p.translation.vector, |m| (p * m).coords)))
            .collect();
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
    let st = stations(&tool, &body, StillRule { still_m: f.still_m, still_s: f.still_s, max_dt: f.max_dt });
    println!("{} stations where the arm held still for {} s (within {} mm)", st.len(), f.still_s, f.still_m * 1e3);
    let pairs: Vec<_> = st.iter().map(|s| (s.mocap, s.base)).collect();
    let fit = match rigid_fit(&pairs) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_INVALID;
        }
    };
    for (k, (s, r)) in st.iter().zip(&fit.residuals).enumerate() {
        let (a, b, n) = (s.mocap, s.base, s.samples);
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
