//! `ros2msg` schema texts, as MCAP's ros2msg profile wants them: the message's own
//! definition, then each dependency after a line of 80 `=` and `MSG: pkg/Type`.

use crate::MsgType;

const SEP: &str = "================================================================================\n";

const TIME: &str = "int32 sec\nuint32 nanosec\n";
const HEADER: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const POINT: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const VECTOR3: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const POSE: &str = "Point position\nQuaternion orientation\n";
const WRENCH: &str = "Vector3 force\nVector3 torque\n";

fn dep(out: &mut String, name: &str, text: &str) {
    out.push_str(SEP);
    out.push_str("MSG: ");
    out.push_str(name);
    out.push('\n');
    out.push_str(text);
}

const POSE_STAMPED: &str = "std_msgs/Header header\ngeometry_msgs/Pose pose\n";
const WRENCH_STAMPED: &str = "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n";
const JOINT_STATE: &str = "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n";
/// `supple_msgs/msg/Impedance`; `ros2/supple_msgs/msg/Impedance.msg` is this text.
pub(crate) const IMPEDANCE: &str = concat!(
    "# Cartesian impedance command of a supple policy (Rozo et al. 2013, Eq. 5).\n",
    "std_msgs/Header header\n",
    "# translational stiffness, 3x3 row-major, N/m\n",
    "float64[9] stiffness\n",
    "# translational damping, 3x3 row-major, N s/m\n",
    "float64[9] damping\n",
    "# force command, N\n",
    "geometry_msgs/Vector3 force\n",
    "# activation weight of each model component\n",
    "float64[] activations\n",
    "# true while an input is stale and the command ramps to the safe stiffness\n",
    "bool safe_mode\n",
);

/// The `.msg` text of each type supple's messages are made of, by `pkg/msg/Type`.
pub(crate) fn msg_text(type_name: &str) -> Option<&'static str> {
    Some(match type_name {
        "builtin_interfaces/msg/Time" => TIME,
        "std_msgs/msg/Header" => HEADER,
        "geometry_msgs/msg/Point" => POINT,
        "geometry_msgs/msg/Quaternion" => QUATERNION,
        "geometry_msgs/msg/Vector3" => VECTOR3,
        "geometry_msgs/msg/Pose" => POSE,
        "geometry_msgs/msg/Wrench" => WRENCH,
        "geometry_msgs/msg/PoseStamped" => POSE_STAMPED,
        "geometry_msgs/msg/WrenchStamped" => WRENCH_STAMPED,
        "sensor_msgs/msg/JointState" => JOINT_STATE,
        "supple_msgs/msg/Impedance" => IMPEDANCE,
        _ => return None,
    })
}

/// The `ros2msg` schema text of a message type, with its dependencies.
pub fn ros2msg_schema(ty: MsgType) -> String {
    let mut s = String::new();
    match ty {
        MsgType::PoseStamped => {
            s.push_str(POSE_STAMPED);
            dep(&mut s, "std_msgs/Header", HEADER);
            dep(&mut s, "builtin_interfaces/Time", TIME);
            dep(&mut s, "geometry_msgs/Pose", POSE);
            dep(&mut s, "geometry_msgs/Point", POINT);
            dep(&mut s, "geometry_msgs/Quaternion", QUATERNION);
        }
        MsgType::WrenchStamped => {
            s.push_str(WRENCH_STAMPED);
            dep(&mut s, "std_msgs/Header", HEADER);
            dep(&mut s, "builtin_interfaces/Time", TIME);
            dep(&mut s, "geometry_msgs/Wrench", WRENCH);
            dep(&mut s, "geometry_msgs/Vector3", VECTOR3);
        }
        MsgType::JointState => {
            s.push_str(JOINT_STATE);
            dep(&mut s, "std_msgs/Header", HEADER);
            dep(&mut s, "builtin_interfaces/Time", TIME);
        }
        MsgType::Impedance => {
            s.push_str(IMPEDANCE);
            dep(&mut s, "std_msgs/Header", HEADER);
            dep(&mut s, "builtin_interfaces/Time", TIME);
            dep(&mut s, "geometry_msgs/Vector3", VECTOR3);
        }
    }
    s
}
