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
const POSE_WITH_COVARIANCE_STAMPED: &str = "std_msgs/Header header\ngeometry_msgs/PoseWithCovariance pose\n";
const POSE_WITH_COVARIANCE: &str = "Pose pose\nfloat64[36] covariance\n";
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

// foxglove_msgs 3.x (the ROS 2 package of the Foxglove SDK's schemas), field for field
const COLOR: &str = "float64 r\nfloat64 g\nfloat64 b\nfloat64 a\n";
const DURATION: &str = TIME;
const KEY_VALUE_PAIR: &str = "string key\nstring value\n";
const ARROW: &str = "geometry_msgs/Pose pose\nfloat64 shaft_length\nfloat64 shaft_diameter\nfloat64 head_length\nfloat64 head_diameter\nfoxglove_msgs/Color color\n";
const CUBE: &str = "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 size\nfoxglove_msgs/Color color\n";
const SPHERE: &str = CUBE;
const CYLINDER: &str =
    "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 size\nfloat64 bottom_scale\nfloat64 top_scale\nfoxglove_msgs/Color color\n";
const LINE: &str = "uint8 LINE_STRIP=0\nuint8 LINE_LOOP=1\nuint8 LINE_LIST=2\nuint8 type\ngeometry_msgs/Pose pose\nfloat64 thickness\nbool scale_invariant\ngeometry_msgs/Point[] points\nfoxglove_msgs/Color color\nfoxglove_msgs/Color[] colors\nuint32[] indices\n";
const TRIANGLES: &str =
    "geometry_msgs/Pose pose\ngeometry_msgs/Point[] points\nfoxglove_msgs/Color color\nfoxglove_msgs/Color[] colors\nuint32[] indices\n";
const TEXT: &str =
    "geometry_msgs/Pose pose\nbool billboard\nfloat64 font_size\nbool scale_invariant\nfoxglove_msgs/Color color\nstring text\n";
const MODEL: &str = "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nfoxglove_msgs/Color color\nbool override_color\nstring url\nstring media_type\nuint8[] data\n";
const SCENE_ENTITY: &str = concat!(
    "builtin_interfaces/Time timestamp\n",
    "string frame_id\n",
    "string id\n",
    "builtin_interfaces/Duration lifetime\n",
    "bool frame_locked\n",
    "foxglove_msgs/KeyValuePair[] metadata\n",
    "foxglove_msgs/ArrowPrimitive[] arrows\n",
    "foxglove_msgs/CubePrimitive[] cubes\n",
    "foxglove_msgs/SpherePrimitive[] spheres\n",
    "foxglove_msgs/CylinderPrimitive[] cylinders\n",
    "foxglove_msgs/LinePrimitive[] lines\n",
    "foxglove_msgs/TriangleListPrimitive[] triangles\n",
    "foxglove_msgs/TextPrimitive[] texts\n",
    "foxglove_msgs/ModelPrimitive[] models\n",
);
const SCENE_ENTITY_DELETION: &str = "builtin_interfaces/Time timestamp\nuint8 MATCHING_ID=0\nuint8 ALL=1\nuint8 type\nstring id\n";
const SCENE_UPDATE: &str = "foxglove_msgs/SceneEntityDeletion[] deletions\nfoxglove_msgs/SceneEntity[] entities\n";
const FRAME_TRANSFORM: &str = "builtin_interfaces/Time timestamp\nstring parent_frame_id\nstring child_frame_id\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n";
const FRAME_TRANSFORMS: &str = "foxglove_msgs/FrameTransform[] transforms\n";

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
        "geometry_msgs/msg/PoseWithCovarianceStamped" => POSE_WITH_COVARIANCE_STAMPED,
        "geometry_msgs/msg/PoseWithCovariance" => POSE_WITH_COVARIANCE,
        "geometry_msgs/msg/WrenchStamped" => WRENCH_STAMPED,
        "sensor_msgs/msg/JointState" => JOINT_STATE,
        "supple_msgs/msg/Impedance" => IMPEDANCE,
        "builtin_interfaces/msg/Duration" => DURATION,
        "foxglove_msgs/msg/Color" => COLOR,
        "foxglove_msgs/msg/KeyValuePair" => KEY_VALUE_PAIR,
        "foxglove_msgs/msg/ArrowPrimitive" => ARROW,
        "foxglove_msgs/msg/CubePrimitive" => CUBE,
        "foxglove_msgs/msg/SpherePrimitive" => SPHERE,
        "foxglove_msgs/msg/CylinderPrimitive" => CYLINDER,
        "foxglove_msgs/msg/LinePrimitive" => LINE,
        "foxglove_msgs/msg/TriangleListPrimitive" => TRIANGLES,
        "foxglove_msgs/msg/TextPrimitive" => TEXT,
        "foxglove_msgs/msg/ModelPrimitive" => MODEL,
        "foxglove_msgs/msg/SceneEntity" => SCENE_ENTITY,
        "foxglove_msgs/msg/SceneEntityDeletion" => SCENE_ENTITY_DELETION,
        "foxglove_msgs/msg/SceneUpdate" => SCENE_UPDATE,
        "foxglove_msgs/msg/FrameTransform" => FRAME_TRANSFORM,
        "foxglove_msgs/msg/FrameTransforms" => FRAME_TRANSFORMS,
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
        MsgType::PoseWithCovarianceStamped => {
            s.push_str(POSE_WITH_COVARIANCE_STAMPED);
            dep(&mut s, "std_msgs/Header", HEADER);
            dep(&mut s, "builtin_interfaces/Time", TIME);
            dep(&mut s, "geometry_msgs/PoseWithCovariance", POSE_WITH_COVARIANCE);
            dep(&mut s, "geometry_msgs/Pose", POSE);
            dep(&mut s, "geometry_msgs/Point", POINT);
            dep(&mut s, "geometry_msgs/Quaternion", QUATERNION);
        }
        MsgType::SceneUpdate => {
            s.push_str(SCENE_UPDATE);
            for (name, text) in [
                ("foxglove_msgs/SceneEntityDeletion", SCENE_ENTITY_DELETION),
                ("foxglove_msgs/SceneEntity", SCENE_ENTITY),
                ("foxglove_msgs/KeyValuePair", KEY_VALUE_PAIR),
                ("foxglove_msgs/ArrowPrimitive", ARROW),
                ("foxglove_msgs/CubePrimitive", CUBE),
                ("foxglove_msgs/SpherePrimitive", SPHERE),
                ("foxglove_msgs/CylinderPrimitive", CYLINDER),
                ("foxglove_msgs/LinePrimitive", LINE),
                ("foxglove_msgs/TriangleListPrimitive", TRIANGLES),
                ("foxglove_msgs/TextPrimitive", TEXT),
                ("foxglove_msgs/ModelPrimitive", MODEL),
                ("foxglove_msgs/Color", COLOR),
                ("builtin_interfaces/Time", TIME),
                ("builtin_interfaces/Duration", DURATION),
                ("geometry_msgs/Pose", POSE),
                ("geometry_msgs/Point", POINT),
                ("geometry_msgs/Quaternion", QUATERNION),
                ("geometry_msgs/Vector3", VECTOR3),
            ] {
                dep(&mut s, name, text);
            }
        }
        MsgType::FrameTransforms => {
            s.push_str(FRAME_TRANSFORMS);
            dep(&mut s, "foxglove_msgs/FrameTransform", FRAME_TRANSFORM);
            dep(&mut s, "builtin_interfaces/Time", TIME);
            dep(&mut s, "geometry_msgs/Vector3", VECTOR3);
            dep(&mut s, "geometry_msgs/Quaternion", QUATERNION);
        }
    }
    s
}
