//! `supple robot inspect`: check a description at a configuration.

use std::path::Path;
use supple_robot::Robot;

/// Prints the pose (4×4), the Jacobian (6×n, linear rows first), the gravity torque and the
/// mass matrix of `link` at q.
pub fn run(urdf: &Path, q: &str, link: Option<&str>, json: bool) -> Result<(), String> {
    let mut robot = Robot::from_urdf(urdf).map_err(|e| e.to_string())?;
    let n = robot.dof();
    let q: Vec<f64> = q
        .split(',')
        .map(|v| v.trim().parse::<f64>().map_err(|_| format!("--q: `{}` is not a number", v.trim())))
        .collect::<Result<_, _>>()?;
    if q.len() != n {
        return Err(format!(
            "--q has {} values; {} has {n} joints ({})",
            q.len(),
            urdf.display(),
            robot.joints().iter().map(|j| j.name.as_str()).collect::<Vec<_>>().join(", ")
        ));
    }
    let link = match link {
        Some(l) => l.to_string(),
        None => robot.frames().last().map(|f| f.name.clone()).ok_or("the model has no links")?,
    };
    let pose = robot.link_pose(&q, &link).map_err(|e| e.to_string())?;
    let mut jac = vec![0.0; 6 * n];
    robot.jacobian(&q, &link, &mut jac).map_err(|e| e.to_string())?;
    let mut g = vec![0.0; n];
    robot.gravity_torque(&q, &mut g).map_err(|e| e.to_string())?;
    let mut m = vec![0.0; n * n];
    robot.mass_matrix(&q, &mut m).map_err(|e| e.to_string())?;
    let h = pose.to_homogeneous();
    let pose_rows: Vec<Vec<f64>> = (0..4).map(|r| (0..4).map(|c| h[(r, c)]).collect()).collect();
    let rows = |v: &[f64], w: usize| -> Vec<Vec<f64>> { v.chunks(w).map(|r| r.to_vec()).collect() };
    if json {
        let v = serde_json::json!({
            "urdf": urdf.display().to_string(),
            "link": link,
            "q": q,
            "pose": pose_rows,
            "jacobian": rows(&jac, n),
            "gravity": g,
            "mass_matrix": rows(&m, n),
        });
        println!("{}", serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?);
        return Ok(());
    }
    let show = |name: &str, rs: &[Vec<f64>]| {
        println!("{name}:");
        for r in rs {
            println!("  {}", r.iter().map(|v| format!("{v:>10.5}")).collect::<Vec<_>>().join(" "));
        }
    };
    println!("{} at q = {:?}, link `{link}`", robot.name(), q);
    show("pose (4×4)", &pose_rows);
    show("jacobian (6×n, linear rows first)", &rows(&jac, n));
    show("gravity torque (N·m)", &[g]);
    show("mass matrix", &rows(&m, n));
    Ok(())
}
