//! The transform from the motion-capture frame to the robot's base, and how it is found:
//! a least-squares rigid fit to paired points (Arun, Huang and Blostein, "Least-squares
//! fitting of two 3-D point sets", IEEE PAMI 1987, with Umeyama's 1991 correction of the
//! reflection case), as `supple calibrate mocap` runs it.

use nalgebra::{Isometry3, Matrix3, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3};
use std::path::Path;

/// A calibration as the optitrack source reads it: the base-frame pose of the
/// motion-capture frame, so that p_base = R p_mocap + t.
#[derive(serde::Serialize, serde::Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// t, m.
    #[serde(deserialize_with = "supple_plugin_api::numbers", serialize_with = "as_list")]
    pub translation: [f64; 3],
    /// R as a unit quaternion qx qy qz qw.
    #[serde(deserialize_with = "supple_plugin_api::numbers", serialize_with = "as_list")]
    pub rotation: [f64; 4],
    /// The fit's RMS residual over its pairs, m (for the record; not used).
    #[serde(default)]
    pub rms_residual_m: Option<f64>,
    /// The pairs it was fitted to.
    #[serde(default)]
    pub pairs: Option<usize>,
}

/// Written as a list `[a, b, …]`, as a user writes it (serde writes arrays as tuples).
fn as_list<S: serde::Serializer, const N: usize>(v: &[f64; N], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(v.iter())
}

impl Calibration {
    /// The identity (mocap frame = base frame).
    pub fn identity() -> Calibration {
        Calibration { translation: [0.0; 3], rotation: [0.0, 0.0, 0.0, 1.0], rms_residual_m: None, pairs: None }
    }
    /// Motive's Y-up frame turned Z-up (a quarter turn about x: y → z, z → −y), with the
    /// origins together: a start before a calibration is made.
    pub fn y_up_to_z_up() -> Calibration {
        let q = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
        Calibration { translation: [0.0; 3], rotation: [q.i, q.j, q.k, q.w], rms_residual_m: None, pairs: None }
    }
    /// From an isometry.
    pub fn from_isometry(t: &Isometry3<f64>) -> Calibration {
        let q = t.rotation;
        Calibration { translation: t.translation.vector.into(), rotation: [q.i, q.j, q.k, q.w], rms_residual_m: None, pairs: None }
    }
    /// The isometry, after checking the numbers: finite, the quaternion of unit norm
    /// (within 1e-6: a file written by hand with 4 digits is refused, not renormalised
    /// silently into another rotation).
    pub fn isometry(&self) -> Result<Isometry3<f64>, String> {
        if !self.translation.iter().chain(&self.rotation).all(|v| v.is_finite()) {
            return Err("the calibration holds a non-finite number".into());
        }
        let [x, y, z, w] = self.rotation;
        let norm = (x * x + y * y + z * z + w * w).sqrt();
        if (norm - 1.0).abs() > 1e-6 {
            return Err(format!("the calibration's rotation [qx, qy, qz, qw] has norm {norm}: expected a unit quaternion"));
        }
        Ok(Isometry3::from_parts(
            Translation3::from(Vector3::from(self.translation)),
            UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
        ))
    }
    /// Reads a calibration file (RON, as `supple calibrate mocap` writes it).
    pub fn read(path: &Path) -> Result<Calibration, String> {
        // a calibration is a few lines: anything past 64 KiB is not one
        let len = std::fs::metadata(path).map_err(|e| format!("{}: {e}", path.display()))?.len();
        if len > 64 * 1024 {
            return Err(format!("{}: {len} bytes, not a calibration (expected (translation: [..], rotation: [..]))", path.display()));
        }
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let c: Calibration = ron::from_str(&text).map_err(|e| {
            format!("{}:{}: {} (expected (translation: [x, y, z], rotation: [qx, qy, qz, qw]))", path.display(), e.span.start, e.code)
        })?;
        c.isometry().map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(c)
    }
    /// The file's text.
    pub fn to_ron(&self) -> String {
        ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default()).unwrap_or_default()
    }
}

/// The fit of [`rigid_fit`].
#[derive(Clone, Debug)]
pub struct Fit {
    /// p_base ≈ T p_mocap.
    pub transform: Isometry3<f64>,
    /// |T a_i − b_i| for each pair, m.
    pub residuals: Vec<f64>,
}

impl Fit {
    /// The RMS of the residuals, m.
    pub fn rms(&self) -> f64 {
        (self.residuals.iter().map(|r| r * r).sum::<f64>() / self.residuals.len().max(1) as f64).sqrt()
    }
}

/// The rigid transform T minimising Σ |T a_i − b_i|² over the pairs (a_i in the mocap
/// frame, b_i in the base frame). Refuses fewer than 3 pairs, non-finite points, and
/// points on one line (their spread across the line below 1 mm leaves the rotation about
/// it undetermined).
pub fn rigid_fit(pairs: &[(Vector3<f64>, Vector3<f64>)]) -> Result<Fit, String> {
    if pairs.len() < 3 {
        return Err(format!("{} pairs: a rigid fit needs at least 3 non-collinear pairs", pairs.len()));
    }
    if !pairs.iter().all(|(a, b)| a.iter().chain(b.iter()).all(|v| v.is_finite())) {
        return Err("a pair holds a non-finite coordinate".into());
    }
    let n = pairs.len() as f64;
    let ca = pairs.iter().map(|p| p.0).sum::<Vector3<f64>>() / n;
    let cb = pairs.iter().map(|p| p.1).sum::<Vector3<f64>>() / n;
    let mut h = Matrix3::zeros();
    let mut spread = Matrix3::zeros();
    for (a, b) in pairs {
        h += (a - ca) * (b - cb).transpose();
        spread += (a - ca) * (a - ca).transpose();
    }
    // the second largest principal spread of the mocap points: 0 on a line
    let mut ev: Vec<f64> = spread.symmetric_eigenvalues().iter().map(|v| (v / n).max(0.0).sqrt()).collect();
    ev.sort_by(|x, y| y.total_cmp(x));
    if ev[1] < 1e-3 {
        return Err(format!(
            "the {} points lie on one line (spread across it {:.2} mm): hold the marker at poses off that line (at least 3 non-collinear)",
            pairs.len(),
            ev[1] * 1e3
        ));
    }
    let svd = h.svd(true, true);
    let (u, v_t) = (svd.u.ok_or("the fit's SVD did not converge")?, svd.v_t.ok_or("the fit's SVD did not converge")?);
    let v = v_t.transpose();
    // a reflection is no rotation: flip the axis of the smallest singular value
    let d = (v * u.transpose()).determinant().signum();
    let r = v * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let t = cb - rot * ca;
    let transform = Isometry3::from_parts(Translation3::from(t), rot);
    let residuals = pairs.iter().map(|(a, b)| (transform * nalgebra::Point3::from(*a) - nalgebra::Point3::from(*b)).norm()).collect();
    Ok(Fit { transform, residuals })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_y_up_turn_takes_motives_up_to_the_bases_up() {
        let t = Calibration::y_up_to_z_up().isometry().unwrap();
        let up = t * nalgebra::Point3::new(0.0, 1.0, 0.0);
        assert!((up - nalgebra::Point3::new(0.0, 0.0, 1.0)).norm() < 1e-12);
        let back = Calibration::from_isometry(&t).isometry().unwrap();
        assert!((back.translation.vector - t.translation.vector).norm() < 1e-12);
    }

    #[test]
    fn a_hand_written_quaternion_not_of_unit_norm_is_refused() {
        let mut c = Calibration::identity();
        c.rotation = [0.0, 0.0, 0.707, 0.707];
        assert!(c.isometry().unwrap_err().contains("norm"));
        c.rotation = [f64::NAN, 0.0, 0.0, 1.0];
        assert!(c.isometry().unwrap_err().contains("non-finite"));
    }
}

/// A calibration as a pipeline gives it.
#[derive(serde::Deserialize, Clone, Debug, PartialEq)]
pub enum CalibrationParam {
    /// The mocap frame is the base frame.
    Identity,
    /// Motive's Y-up frame turned Z-up about the same origin ([`Calibration::y_up_to_z_up`]).
    YUpToZUp,
    /// p_base = R p_mocap + t.
    Transform {
        /// t, m.
        #[serde(deserialize_with = "supple_plugin_api::numbers")]
        translation: [f64; 3],
        /// R, qx qy qz qw.
        #[serde(deserialize_with = "supple_plugin_api::numbers")]
        rotation: [f64; 4],
    },
    /// A file written by `supple calibrate mocap` (relative to the pipeline's folder).
    File(String),
}

impl CalibrationParam {
    /// The transform; a file is read here (`resolve` turns its path into one).
    pub fn isometry(&self, resolve: impl Fn(&str) -> std::path::PathBuf) -> Result<Isometry3<f64>, String> {
        match self {
            CalibrationParam::Identity => Calibration::identity().isometry(),
            CalibrationParam::YUpToZUp => Calibration::y_up_to_z_up().isometry(),
            CalibrationParam::Transform { translation, rotation } => {
                Calibration { translation: *translation, rotation: *rotation, rms_residual_m: None, pairs: None }.isometry()
            }
            CalibrationParam::File(f) => Calibration::read(&resolve(f))?.isometry(),
        }
    }
    /// Checks what can be checked without the file system.
    pub fn check(&self) -> Result<(), String> {
        match self {
            CalibrationParam::File(_) => Ok(()),
            c => c.isometry(|f| std::path::PathBuf::from(f)).map(drop),
        }
    }
}

/// When the arm counts as held still at a station.
#[derive(Clone, Copy, Debug)]
pub struct StillRule {
    /// The tool within this of where it stopped, m ...
    pub still_m: f64,
    /// ... for at least this long, s.
    pub still_s: f64,
    /// A mocap sample is paired with the tool sample nearest in time, within this, s.
    pub max_dt: f64,
}

/// A station: where the arm held still, the mean of its time-matched pairs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Station {
    /// The marker in the mocap frame, m.
    pub mocap: Vector3<f64>,
    /// The marker in the base frame (from the arm's tool pose), m.
    pub base: Vector3<f64>,
    /// The pairs averaged.
    pub samples: usize,
}

/// A pose's stamp (ns) and transform; none where its quaternion is degenerate or its
/// position not finite.
pub fn stamped_pose(p: &supple_msgs::PoseStamped) -> Option<(i64, Isometry3<f64>)> {
    let (t, q) = (&p.pose.position, &p.pose.orientation);
    let q = Quaternion::new(q.w, q.x, q.y, q.z);
    if !(q.norm() > 0.5) || ![t.x, t.y, t.z].iter().all(|v| v.is_finite()) {
        return None;
    }
    Some((p.header.stamp.as_nanos(), Isometry3::from_parts(Translation3::new(t.x, t.y, t.z), UnitQuaternion::from_quaternion(q))))
}

/// The stations of two position series sorted by time (the tool's marker in the base
/// frame, the marker in the mocap frame): each mocap sample paired with the nearest tool
/// sample within `rule.max_dt`, then the runs of pairs over which the tool stayed within
/// `rule.still_m` of the run's first for at least `rule.still_s`, each averaged.
pub fn stations(tool: &[(i64, Vector3<f64>)], body: &[(i64, Vector3<f64>)], rule: StillRule) -> Vec<Station> {
    let mut pairs = Vec::new();
    for (t, a) in body {
        let i = tool.partition_point(|(s, _)| s < t);
        let near = [i.checked_sub(1), Some(i)].into_iter().flatten().filter_map(|j| tool.get(j)).min_by_key(|(s, _)| (s - t).abs());
        if let Some((s, b)) = near {
            if ((s - t).abs() as f64) * 1e-9 <= rule.max_dt {
                pairs.push((*t, *a, *b));
            }
        }
    }
    let mut out = Vec::new();
    let mut run: Vec<(i64, Vector3<f64>, Vector3<f64>)> = Vec::new();
    let close = |run: &mut Vec<(i64, Vector3<f64>, Vector3<f64>)>, out: &mut Vec<Station>| {
        if let (Some(first), Some(last)) = (run.first(), run.last()) {
            if (last.0 - first.0) as f64 * 1e-9 >= rule.still_s {
                let n = run.len() as f64;
                let mocap = run.iter().map(|p| p.1).sum::<Vector3<f64>>() / n;
                let base = run.iter().map(|p| p.2).sum::<Vector3<f64>>() / n;
                out.push(Station { mocap, base, samples: run.len() });
            }
        }
        run.clear();
    };
    for p in pairs {
        if run.first().is_some_and(|f0| (p.2 - f0.2).norm() > rule.still_m) {
            close(&mut run, &mut out);
        }
        run.push(p);
    }
    close(&mut run, &mut out);
    out
}
