//! The runtime's generic built-in nodes: a signal generator, a printer, a recorder and a
//! replay source. Small on purpose: tests and examples use them, domain work lives in plugins.

pub mod printer;
pub mod record;
pub mod replay;
pub mod signal;

use crate::registry::Registry;

/// Registers the generic built-ins.
pub fn register(r: &mut Registry) {
    r.register(signal::SignalPlugin);
    r.register(printer::PrinterPlugin);
    r.register(record::RecordPlugin);
    r.register(replay::ReplayPlugin);
}
