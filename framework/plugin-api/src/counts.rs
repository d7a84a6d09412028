//! One shape for what a device counts (datagrams taken, lost, refused, ...): the counts
//! by name, which a node reports as its counters and the command's tools print.

/// A device's or a link's counts, each by name, in a fixed order.
pub trait Counts {
    /// The counts by name.
    fn counts(&self) -> Vec<(&'static str, u64)>;
}

/// A node's counters ([`Node::counters`](crate::Node::counters)) from its device's counts;
/// none while it has no device (before `start`, or after a failed one).
pub fn counters_of(device: Option<&impl Counts>) -> Vec<(String, u64)> {
    device.map(|d| d.counts().into_iter().map(|(k, v)| (k.to_string(), v)).collect()).unwrap_or_default()
}
