//! ROS 2's rules for names (rcl's), which a pipeline's ROS topics (`pipeline/`) and the
//! plan's names of nodes and topics on the ROS graph (`plan.rs`) both keep.

/// Whether `t` is a ROS 2 name token (rcl's rule): letters, digits and `_`, not
/// starting with a digit.
pub fn is_ros_token(t: &str) -> bool {
    !t.is_empty() && !t.starts_with(|c: char| c.is_ascii_digit()) && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// A supple name as a ROS 2 name token: characters other than letters, digits and `_`
/// become `_`, and a leading digit gets a `_` before it (`load-comp` → `load_comp`).
pub fn ros_token(name: &str) -> String {
    let mut s: String = name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '_' }).collect();
    if s.is_empty() || s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert(0, '_');
    }
    s
}
