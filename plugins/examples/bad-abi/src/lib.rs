//! A test plugin that declares a future ABI version (999): the loader must refuse it
//! with a message naming both versions, without calling any of its functions.

use supple_plugin_api::abi::{guest, PluginDeclaration, PluginVTable, API_VERSION};
use supple_plugin_api::Role;

unsafe extern "C" fn describe(_out: *mut supple_plugin_api::abi::OutBuf, _err: *mut supple_plugin_api::abi::OutBuf) -> i32 {
    // Never called by a loader that checks the version first.
    std::process::abort()
}

unsafe extern "C" fn no_ports(
    _p: u32,
    _params: supple_plugin_api::abi::Bytes,
    _out: *mut supple_plugin_api::abi::OutBuf,
    _err: *mut supple_plugin_api::abi::OutBuf,
) -> i32 {
    std::process::abort()
}

unsafe extern "C" fn no_node(
    _p: u32,
    _params: supple_plugin_api::abi::Bytes,
    _ctx: *const supple_plugin_api::abi::AbiNodeContext,
    _err: *mut supple_plugin_api::abi::OutBuf,
) -> *mut std::ffi::c_void {
    std::process::abort()
}

unsafe extern "C" fn no_estimator(
    _p: u32,
    _params: supple_plugin_api::abi::Bytes,
    _err: *mut supple_plugin_api::abi::OutBuf,
) -> *mut std::ffi::c_void {
    std::process::abort()
}

static DECLARATION: PluginDeclaration = PluginDeclaration {
    abi_version: 999,
    roles: Role::Processor.bit(),
    api_version: API_VERSION.as_ptr(),
    vtable: PluginVTable {
        describe,
        ports: no_ports,
        create_node: no_node,
        start: guest::start,
        step: guest::step,
        stop: guest::stop,
        ready_to_stop: guest::ready_to_stop,
        destroy_node: guest::destroy_node,
        create_estimator: no_estimator,
        estimate: guest::estimate,
        destroy_estimator: guest::destroy_estimator,
    },
};

/// The declaration, as `export_plugin!` would export it, but with ABI version 999.
#[unsafe(no_mangle)]
#[allow(non_upper_case_globals)]
pub static supple_plugin_declaration: &PluginDeclaration = &DECLARATION;
