//! The ROS 2 interface package `ros2/supple_msgs` describes the message supple publishes:
//! its `.msg` text hashes (REP 2011) to the RIHS01 value in supple's keys and tokens.

use supple_msgs::type_hash::{describe, known_msg_text};
use supple_msgs::MsgType;

#[test]
fn the_ros2_package_msg_hashes_to_the_published_type_hash() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../ros2/supple_msgs/msg/Impedance.msg");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    // the package's own text for its type; the standard types it references as ROS has them
    let texts = |t: &str| if t == "supple_msgs/msg/Impedance" { Some(text.clone()) } else { known_msg_text(t) };
    let (main, refs) = describe("supple_msgs/msg/Impedance", &texts).unwrap();
    assert_eq!(
        supple_msgs::type_hash::rihs01(&main, &refs),
        MsgType::Impedance.type_hash(),
        "{} and supple's layout differ",
        path.display()
    );
    // and the package names the dependencies its message uses
    let pkg = std::fs::read_to_string(path.parent().unwrap().join("../package.xml")).unwrap();
    let cmake = std::fs::read_to_string(path.parent().unwrap().join("../CMakeLists.txt")).unwrap();
    for dep in refs.iter().map(|d| d.type_name.split('/').next().unwrap()).filter(|p| *p != "builtin_interfaces") {
        assert!(pkg.contains(&format!("<depend>{dep}</depend>")), "package.xml does not depend on {dep}");
        assert!(cmake.contains(dep), "CMakeLists.txt does not name {dep}");
    }
}
