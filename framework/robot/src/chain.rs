//! Reading a URDF into a serial chain of moving bodies.

use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};
use std::collections::HashMap;
use std::path::Path;

/// What went wrong, and where.
#[derive(Clone, Debug, PartialEq)]
pub enum RobotError {
    /// The URDF could not be read or parsed.
    Parse {
        /// The file.
        file: String,
        /// The parser's message.
        message: String,
    },
    /// The URDF describes something this model does not support.
    Unsupported {
        /// The file.
        file: String,
        /// The joint (or link) concerned.
        joint: String,
        /// What is unsupported and what is expected.
        message: String,
    },
    /// An argument of the wrong size or with non-finite values.
    Input(String),
    /// No link of that name.
    UnknownLink(String),
    /// The mass matrix is not positive definite (a body without inertia).
    Singular,
}

impl std::fmt::Display for RobotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RobotError::Parse { file, message } => write!(f, "{file}: the URDF does not parse: {message}"),
            RobotError::Unsupported { file, joint, message } => write!(f, "{file}: `{joint}`: {message}"),
            RobotError::Input(m) => f.write_str(m),
            RobotError::UnknownLink(l) => write!(f, "no link `{l}` in the model"),
            RobotError::Singular => f.write_str("the mass matrix is not positive definite; does every moving body have mass and inertia?"),
        }
    }
}

impl std::error::Error for RobotError {}

/// A moving joint of the chain.
#[derive(Clone, Debug)]
pub struct ChainJoint {
    /// URDF name.
    pub name: String,
    /// From the parent body's frame to the joint frame (before the rotation).
    pub origin: Isometry3<f64>,
    /// Rotation axis in the joint frame (unit).
    pub axis: Unit<Vector3<f64>>,
    /// Position limits, rad (±∞ for a continuous joint).
    pub lower: f64,
    /// Upper position limit, rad.
    pub upper: f64,
    /// Velocity limit, rad/s (∞ if not given).
    pub velocity: f64,
    /// Torque limit, N·m (∞ if not given).
    pub effort: f64,
}

/// The inertia of a moving body (with the fixed links it carries), in its own frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// The URDF link whose frame is the body frame.
    pub link: String,
    /// Mass, kg.
    pub mass: f64,
    /// First moment of mass m·c, kg·m.
    pub first_moment: Vector3<f64>,
    /// Rotational inertia about the body frame's origin, kg·m².
    pub inertia_origin: Matrix3<f64>,
}

impl Body {
    fn empty(link: &str) -> Self {
        Body { link: link.into(), mass: 0.0, first_moment: Vector3::zeros(), inertia_origin: Matrix3::zeros() }
    }
    /// Adds a rigid body of mass `m`, centre `c` and inertia `ic` about its centre (all in
    /// this body's frame).
    pub fn add(&mut self, m: f64, c: Vector3<f64>, ic: Matrix3<f64>) {
        self.mass += m;
        self.first_moment += c * m;
        self.inertia_origin += ic + (Matrix3::identity() * c.dot(&c) - c * c.transpose()) * m;
    }
    /// The centre of mass in the body frame (zero for a massless body).
    pub fn com(&self) -> Vector3<f64> {
        if self.mass > 0.0 {
            self.first_moment / self.mass
        } else {
            Vector3::zeros()
        }
    }
}

/// A named frame: a URDF link, rigidly attached to a body (or to the base).
#[derive(Clone, Debug)]
pub struct Frame {
    /// URDF link name.
    pub name: String,
    /// The moving body it is attached to; `None` for the base.
    pub body: Option<usize>,
    /// Its pose in that body's frame.
    pub offset: Isometry3<f64>,
}

/// The chain read from a URDF.
#[derive(Clone, Debug)]
pub struct Chain {
    pub(crate) name: String,
    /// The file it was read from, for messages.
    pub(crate) file: String,
    pub(crate) joints: Vec<ChainJoint>,
    pub(crate) bodies: Vec<Body>,
    pub(crate) frames: Vec<Frame>,
    pub(crate) base_inertia: Body,
}

pub(crate) fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let r = UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]);
    Isometry3::from_parts(Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]), r)
}

fn inertial(l: &urdf_rs::Link) -> (f64, Isometry3<f64>, Matrix3<f64>) {
    let i = &l.inertial.inertia;
    let m = Matrix3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz);
    (l.inertial.mass.value, pose(&l.inertial.origin), m)
}

impl Chain {
    /// Reads a URDF file.
    pub fn from_file(path: &Path) -> Result<Chain, RobotError> {
        let file = path.display().to_string();
        let text =
            std::fs::read_to_string(path).map_err(|e| RobotError::Parse { file: file.clone(), message: format!("cannot read: {e}") })?;
        Chain::from_str(&text, &file)
    }

    /// Reads URDF text (`file` names it in errors).
    pub fn from_str(text: &str, file: &str) -> Result<Chain, RobotError> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| RobotError::Parse { file: file.into(), message: e.to_string() })?;
        let unsupported = |joint: &str, message: String| RobotError::Unsupported { file: file.into(), joint: joint.into(), message };
        let links: HashMap<&str, &urdf_rs::Link> = robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
        let mut parent_of: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
        let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
        for j in &robot.joints {
            for l in [&j.parent.link, &j.child.link] {
                if !links.contains_key(l.as_str()) {
                    return Err(unsupported(&j.name, format!("names link `{l}`, which the file does not define")));
                }
            }
            if let Some(other) = parent_of.insert(&j.child.link, j) {
                return Err(unsupported(
                    &j.name,
                    format!("link `{}` is the child of both `{}` and `{}`: loops are not supported", j.child.link, other.name, j.name),
                ));
            }
            children.entry(&j.parent.link).or_default().push(j);
        }
        let roots: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).filter(|l| !parent_of.contains_key(l)).collect();
        if roots.len() != 1 {
            let message = if roots.is_empty() {
                "every link has a parent: the joints form a loop".to_string()
            } else {
                format!("{} links have no parent ({}); expected one tree", roots.len(), roots.join(", "))
            };
            return Err(unsupported(roots.first().copied().unwrap_or(&robot.name), message));
        }
        let root = roots[0];
        let mut chain = Chain {
            name: robot.name.clone(),
            file: file.into(),
            joints: vec![],
            bodies: vec![],
            frames: vec![],
            base_inertia: Body::empty(root),
        };
        // Depth-first from the root: (link, body it rides on, its pose in that body).
        let mut stack: Vec<(&str, Option<usize>, Isometry3<f64>)> = vec![(root, None, Isometry3::identity())];
        let mut has_moving_child: Vec<bool> = vec![false]; // per body + 1 (index 0 = base)
        let mut visited = 0usize;
        while let Some((link, body, offset)) = stack.pop() {
            visited += 1;
            if visited > robot.links.len() {
                return Err(unsupported(link, "the joints form a loop".into()));
            }
            chain.frames.push(Frame { name: link.into(), body, offset });
            let (m, ipose, ic) = inertial(links[link]);
            if m < 0.0 || !m.is_finite() {
                return Err(unsupported(link, format!("link mass {m}; expected a finite mass ≥ 0")));
            }
            if m > 0.0 {
                let p = offset * ipose;
                let r = p.rotation.to_rotation_matrix();
                let target = match body {
                    Some(b) => &mut chain.bodies[b],
                    None => &mut chain.base_inertia,
                };
                target.add(m, p.translation.vector, r * ic * r.transpose());
            }
            for j in children.get(link).map(|v| v.as_slice()).unwrap_or(&[]) {
                let origin = offset * pose(&j.origin);
                match j.joint_type {
                    urdf_rs::JointType::Fixed => stack.push((&j.child.link, body, origin)),
                    urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                        let slot = body.map_or(0, |b| b + 1);
                        if has_moving_child[slot] {
                            return Err(unsupported(
                                &j.name,
                                format!(
                                    "link `{link}` (or a link fixed to it) carries a second moving joint: only serial chains are supported"
                                ),
                            ));
                        }
                        has_moving_child[slot] = true;
                        let axis = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
                        if !axis.iter().all(|v| v.is_finite()) || axis.norm() <= 1e-9 {
                            return Err(unsupported(&j.name, format!("axis {:?}; expected a non-zero direction", j.axis.xyz.0)));
                        }
                        let continuous = j.joint_type == urdf_rs::JointType::Continuous;
                        let lim = &j.limit;
                        let (lower, upper) = if continuous { (f64::NEG_INFINITY, f64::INFINITY) } else { (lim.lower, lim.upper) };
                        if !continuous && (lower.is_nan() || upper.is_nan() || lower > upper) {
                            return Err(unsupported(&j.name, format!("limits {lower} … {upper}; expected lower ≤ upper")));
                        }
                        let nonzero = |v: f64| if v > 0.0 { v } else { f64::INFINITY };
                        chain.joints.push(ChainJoint {
                            name: j.name.clone(),
                            origin,
                            axis: Unit::new_normalize(axis),
                            lower,
                            upper,
                            velocity: nonzero(lim.velocity),
                            effort: nonzero(lim.effort),
                        });
                        chain.bodies.push(Body::empty(&j.child.link));
                        has_moving_child.push(false);
                        stack.push((&j.child.link, Some(chain.bodies.len() - 1), Isometry3::identity()));
                    }
                    ref other => {
                        return Err(unsupported(
                            &j.name,
                            format!("joint type {other:?} is not supported; expected revolute, continuous or fixed"),
                        ))
                    }
                }
            }
        }
        if chain.joints.is_empty() {
            return Err(unsupported(root, "the model has no revolute joint".into()));
        }
        Ok(chain)
    }
}
