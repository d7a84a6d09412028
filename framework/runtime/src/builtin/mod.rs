//! The runtime's generic built-in nodes: a signal generator, a printer, a recorder and a
//! replay source. Small on purpose: tests and examples use them, domain work lives in plugins.

pub mod printer;
pub mod record;
pub mod replay;
pub mod signal;

use supple_plugin_api::Plugin;

/// Hands the generic built-ins to a registry, as each plugin crate hands over its own
/// (`register(|p| registry.register_boxed(p))`): the registry knows no plugin by name.
pub fn register(mut add: impl FnMut(Box<dyn Plugin>)) {
    add(Box::new(signal::SignalPlugin));
    add(Box::new(printer::PrinterPlugin));
    add(Box::new(record::RecordPlugin));
    add(Box::new(replay::ReplayPlugin));
}
