//! placeholder until the crate lands in this session
use supple_plugin_api::Plugin;
/// Registers the plugins of this crate.
pub fn register(_add: impl FnMut(Box<dyn Plugin>)) {}
