//! The C ABI between the runtime and a plugin in a shared library.
//!
//! A plugin library exports one static, [`PluginDeclaration`], under the symbol
//! [`DECLARATION_SYMBOL`]. Its first field is the ABI version, at offset 0 in every
//! version, so a loader reads it before anything else and refuses a mismatch without
//! touching the rest. Only C-compatible values cross: integers, floats, UTF-8 text as
//! (pointer, length) and messages as CDR payloads. Every call into the plugin runs inside
//! `catch_unwind`, so a panic becomes an error status with its message, never an unwind
//! across the boundary.
//!
//! Text results (descriptions, port lists, error messages) are written into a
//! caller-owned [`OutBuf`]; when `len > cap` after the call the text was cut and the
//! caller may retry with a larger buffer (only the pure queries are retried).
//!
//! Plugin authors never write any of this: [`crate::export_plugin!`] does.

use std::ffi::c_void;

/// The version of this ABI. Bumped on any change of [`PluginDeclaration`] or [`PluginVTable`],
/// together with the crate's minor version: supple-plugin-api 0.N.x speaks ABI N, so a
/// plugin built against any 0.N.x loads into a supple of ABI N (checked at compile time).
pub const ABI_VERSION: u32 = 3;

/// A version component (`env!("CARGO_PKG_VERSION_MINOR")`) as a number, at compile time.
const fn version_number(s: &str) -> u32 {
    let (b, mut i, mut v) = (s.as_bytes(), 0, 0u32);
    while i < b.len() {
        v = v * 10 + (b[i] - b'0') as u32;
        i += 1;
    }
    v
}

const _: () = assert!(
    version_number(env!("CARGO_PKG_VERSION_MAJOR")) == 0 && version_number(env!("CARGO_PKG_VERSION_MINOR")) == ABI_VERSION,
    "supple-plugin-api's version must be 0.<ABI_VERSION>.x: bump its minor version with the ABI"
);
/// The exported symbol holding the [`PluginDeclaration`].
pub const DECLARATION_SYMBOL: &[u8] = b"supple_plugin_declaration\0";
/// The supple-plugin-api version a plugin was built against, NUL-terminated.
pub const API_VERSION: &[u8] = concat!(env!("CARGO_PKG_VERSION"), "\0").as_bytes();

/// A `step` flag: the run is stopping ([`crate::StepIo::stopping`]).
pub const STEP_STOPPING: u32 = 1;

/// The call succeeded.
pub const STATUS_OK: i32 = 0;
/// The call failed; the error buffer says why.
pub const STATUS_ERROR: i32 = 1;
/// The plugin panicked; the error buffer holds the panic message.
pub const STATUS_PANIC: i32 = 2;

/// Borrowed bytes: `len` bytes at `ptr` (`ptr` may be null when `len` is 0).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct Bytes {
    /// First byte.
    pub ptr: *const u8,
    /// Number of bytes.
    pub len: usize,
}

impl Bytes {
    /// Borrows a slice.
    pub fn from_slice(s: &[u8]) -> Bytes {
        Bytes { ptr: s.as_ptr(), len: s.len() }
    }
    /// An empty value.
    pub const EMPTY: Bytes = Bytes { ptr: std::ptr::null(), len: 0 };
    /// The bytes as a slice.
    ///
    /// # Safety
    /// `ptr` must point to `len` readable bytes that outlive the returned slice.
    pub unsafe fn as_slice<'a>(&self) -> &'a [u8] {
        if self.len == 0 || self.ptr.is_null() {
            &[]
        } else {
            std::slice::from_raw_parts(self.ptr, self.len)
        }
    }
}

/// A caller-owned buffer the plugin writes text into.
#[repr(C)]
#[derive(Debug)]
pub struct OutBuf {
    /// Start of the buffer.
    pub ptr: *mut u8,
    /// Its capacity.
    pub cap: usize,
    /// Set by the plugin: the full length of the text (may exceed `cap`; then it was cut).
    pub len: usize,
}

/// The node context at the ABI.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct AbiNodeContext {
    /// Node name, UTF-8.
    pub name: Bytes,
    /// Seed for the node's random numbers.
    pub seed: u64,
    /// Node rate, Hz.
    pub rate_hz: f64,
    /// 0 sim, 1 wall.
    pub clock: u32,
    /// The clock's origin, ns (`NodeContext::epoch`).
    pub epoch_ns: i64,
    /// Output folder, UTF-8.
    pub out_dir: Bytes,
    /// Pipeline folder, UTF-8.
    pub base_dir: Bytes,
}

/// No message has arrived on this input yet.
pub const INPUT_NONE: u8 = 0;
/// The input holds the same message as at the previous step (bytes are not sent again).
pub const INPUT_UNCHANGED: u8 = 1;
/// A new message, in `bytes`.
pub const INPUT_NEW: u8 = 2;

/// One input for a step.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct AbiInput {
    /// The CDR payload when `state` is [`INPUT_NEW`].
    pub bytes: Bytes,
    /// [`INPUT_NONE`], [`INPUT_UNCHANGED`] or [`INPUT_NEW`].
    pub state: u8,
}

/// One output of a step, filled by the plugin.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct AbiOutput {
    /// The CDR payload, in plugin memory valid until the next call on the instance.
    pub bytes: Bytes,
    /// 1 when the node wrote this output during the step.
    pub written: u8,
}

/// The functions of a plugin library. `plugin` indexes the plugins of the description.
#[repr(C)]
#[derive(Clone, Copy)]
#[allow(missing_docs)]
pub struct PluginVTable {
    /// Writes the RON text of `Vec<PluginInfo>`.
    pub describe: unsafe extern "C" fn(out: *mut OutBuf, err: *mut OutBuf) -> i32,
    /// Writes the RON text of the `Ports` for these parameters (RON text).
    pub ports: unsafe extern "C" fn(plugin: u32, params: Bytes, out: *mut OutBuf, err: *mut OutBuf) -> i32,
    /// Makes a node; null on failure.
    pub create_node: unsafe extern "C" fn(plugin: u32, params: Bytes, ctx: *const AbiNodeContext, err: *mut OutBuf) -> *mut c_void,
    pub start: unsafe extern "C" fn(node: *mut c_void, ctx: *const AbiNodeContext, err: *mut OutBuf) -> i32,
    /// `flags`: [`STEP_STOPPING`] while the run is stopping.
    pub step: unsafe extern "C" fn(
        node: *mut c_void,
        now_ns: i64,
        tick: u64,
        flags: u32,
        inputs: *const AbiInput,
        n_inputs: usize,
        outputs: *mut AbiOutput,
        n_outputs: usize,
        err: *mut OutBuf,
    ) -> i32,
    pub stop: unsafe extern "C" fn(node: *mut c_void, err: *mut OutBuf) -> i32,
    /// 1 when the node is ready to stop, 0 when not yet (`Node::ready_to_stop`).
    pub ready_to_stop: unsafe extern "C" fn(node: *mut c_void) -> u8,
    pub destroy_node: unsafe extern "C" fn(node: *mut c_void),
    /// Makes an estimator; null on failure.
    pub create_estimator: unsafe extern "C" fn(plugin: u32, params: Bytes, err: *mut OutBuf) -> *mut c_void,
    /// `n` points: offsets, forces (n×3), weights (n), covariances (n×9) → 9 values at `out`.
    pub estimate: unsafe extern "C" fn(
        estimator: *mut c_void,
        n: usize,
        offsets: *const f64,
        forces: *const f64,
        weights: *const f64,
        covariances: *const f64,
        out: *mut f64,
        err: *mut OutBuf,
    ) -> i32,
    pub destroy_estimator: unsafe extern "C" fn(estimator: *mut c_void),
}

/// What a plugin library exports under [`DECLARATION_SYMBOL`].
#[repr(C)]
pub struct PluginDeclaration {
    /// [`ABI_VERSION`] of the supple-plugin-api the library was built with. Always first.
    pub abi_version: u32,
    /// The roles it provides, as a mask of [`crate::Role::bit`].
    pub roles: u32,
    /// The supple-plugin-api version it was built with, NUL-terminated.
    pub api_version: *const u8,
    /// Its functions.
    pub vtable: PluginVTable,
}

// The declaration is immutable and its pointers point at 'static data.
unsafe impl Sync for PluginDeclaration {}

/// Writes `text` into an [`OutBuf`], cutting it at `cap` and recording the full length.
///
/// # Safety
/// `out` is null or points to a valid `OutBuf` whose `ptr` has `cap` writable bytes.
pub unsafe fn write_out(out: *mut OutBuf, text: &str) {
    if out.is_null() {
        return;
    }
    let out = &mut *out;
    let n = text.len().min(out.cap);
    if n > 0 && !out.ptr.is_null() {
        std::ptr::copy_nonoverlapping(text.as_ptr(), out.ptr, n);
    }
    out.len = text.len();
}

/// The plugin side of the ABI: generic bodies for the functions [`crate::export_plugin!`]
/// generates. Each one catches panics.
///
/// # Safety
/// These are called by a supple host through the declaration's function pointers: every
/// pointer argument is null or valid for the sizes passed beside it, node and estimator
/// handles are ones this library returned, and `OutBuf`s have `cap` writable bytes.
#[allow(clippy::missing_safety_doc)] // the contract above holds for every function here
pub mod guest {
    use super::*;
    use crate::{ComponentData, Estimator, Node, NodeContext, NodeError, Params, Plugin, Ports, StepIo, StepIoBackend};
    use std::panic::{catch_unwind, AssertUnwindSafe};
    use supple_msgs::{Msg, Time};

    fn panic_text(p: Box<dyn std::any::Any + Send>) -> String {
        if let Some(s) = p.downcast_ref::<&str>() {
            s.to_string()
        } else if let Some(s) = p.downcast_ref::<String>() {
            s.clone()
        } else {
            "a panic without a message".into()
        }
    }

    /// Runs `f`, turning an error or a panic into a status and a message.
    unsafe fn guarded(err: *mut OutBuf, what: &str, f: impl FnOnce() -> Result<(), String>) -> i32 {
        match catch_unwind(AssertUnwindSafe(f)) {
            Ok(Ok(())) => STATUS_OK,
            Ok(Err(e)) => {
                write_out(err, &e);
                STATUS_ERROR
            }
            Err(p) => {
                write_out(err, &format!("plugin panicked in {what}: {}", panic_text(p)));
                STATUS_PANIC
            }
        }
    }

    fn plugin(plugins: &[Box<dyn Plugin>], i: u32) -> Result<&dyn Plugin, String> {
        plugins.get(i as usize).map(|p| p.as_ref()).ok_or_else(|| format!("no plugin number {i}"))
    }

    unsafe fn text<'a>(b: Bytes, what: &str) -> Result<&'a str, String> {
        std::str::from_utf8(b.as_slice()).map_err(|_| format!("{what}: expected UTF-8 text"))
    }

    unsafe fn context(ctx: *const AbiNodeContext) -> Result<NodeContext, String> {
        if ctx.is_null() {
            return Err("null node context".into());
        }
        let c = &*ctx;
        Ok(NodeContext {
            name: text(c.name, "node name")?.to_string(),
            seed: c.seed,
            rate_hz: c.rate_hz,
            clock: if c.clock == 0 { crate::ClockKind::Sim } else { crate::ClockKind::Wall },
            epoch: supple_msgs::Time::from_nanos(c.epoch_ns),
            out_dir: text(c.out_dir, "output folder")?.into(),
            base_dir: text(c.base_dir, "pipeline folder")?.into(),
        })
    }

    /// `describe`: the plugins' infos as RON.
    pub unsafe fn describe(plugins: &[Box<dyn Plugin>], out: *mut OutBuf, err: *mut OutBuf) -> i32 {
        guarded(err, "describe", || {
            let infos: Vec<_> = plugins.iter().map(|p| p.info()).collect();
            let s = ron::to_string(&infos).map_err(|e| e.to_string())?;
            write_out(out, &s);
            Ok(())
        })
    }

    /// `ports`: a plugin's ports for some parameters, as RON.
    pub unsafe fn ports(plugins: &[Box<dyn Plugin>], i: u32, params: Bytes, out: *mut OutBuf, err: *mut OutBuf) -> i32 {
        guarded(err, "ports", || {
            let p = plugin(plugins, i)?;
            let params = Params::from_ron(text(params, "parameters")?);
            let ports = p.ports(&params).map_err(|e| e.to_string())?;
            write_out(out, &ron::to_string(&ports).map_err(|e| e.to_string())?);
            Ok(())
        })
    }

    /// A node living in the plugin, with the decoded inputs and encoded outputs of its steps.
    pub struct GuestNode {
        node: Box<dyn Node>,
        ports: Ports,
        inputs: Vec<Option<Msg>>,
        fresh: Vec<bool>,
        outputs: Vec<Msg>,
        written: Vec<bool>,
        encoded: Vec<Vec<u8>>,
    }

    struct GuestIo<'a> {
        inputs: &'a [Option<Msg>],
        fresh: &'a [bool],
        outputs: &'a mut [Msg],
        written: &'a mut [bool],
    }

    impl StepIoBackend for GuestIo<'_> {
        fn input(&self, port: usize) -> Option<&Msg> {
            self.inputs.get(port).and_then(|m| m.as_ref())
        }
        fn input_fresh(&self, port: usize) -> bool {
            self.fresh.get(port).copied().unwrap_or(false)
        }
        fn output(&mut self, port: usize) -> Option<&mut Msg> {
            let w = self.written.get_mut(port)?;
            *w = true;
            self.outputs.get_mut(port)
        }
    }

    /// `create_node`.
    pub unsafe fn create_node(
        plugins: &[Box<dyn Plugin>],
        i: u32,
        params: Bytes,
        ctx: *const AbiNodeContext,
        err: *mut OutBuf,
    ) -> *mut c_void {
        let mut made: *mut c_void = std::ptr::null_mut();
        guarded(err, "create", || {
            let p = plugin(plugins, i)?;
            let params = Params::from_ron(text(params, "parameters")?);
            let ctx = context(ctx)?;
            let ports = p.ports(&params).map_err(|e| e.to_string())?;
            let node = p.create_node(&params, &ctx).map_err(|e| e.message)?;
            let g = GuestNode {
                node,
                inputs: vec![None; ports.inputs.len()],
                fresh: vec![false; ports.inputs.len()],
                outputs: ports.outputs.iter().map(|p| p.ty.default_msg()).collect(),
                written: vec![false; ports.outputs.len()],
                encoded: vec![Vec::new(); ports.outputs.len()],
                ports,
            };
            made = Box::into_raw(Box::new(g)) as *mut c_void;
            Ok(())
        });
        made
    }

    /// `start`.
    pub unsafe extern "C" fn start(node: *mut c_void, ctx: *const AbiNodeContext, err: *mut OutBuf) -> i32 {
        guarded(err, "start", || {
            let g = (node as *mut GuestNode).as_mut().ok_or("null node")?;
            let ctx = context(ctx)?;
            g.node.start(&ctx).map_err(|e| e.message)
        })
    }

    /// `step`: decodes new inputs, steps the node, encodes what it wrote.
    #[allow(clippy::too_many_arguments)]
    pub unsafe extern "C" fn step(
        node: *mut c_void,
        now_ns: i64,
        tick: u64,
        flags: u32,
        inputs: *const AbiInput,
        n_inputs: usize,
        outputs: *mut AbiOutput,
        n_outputs: usize,
        err: *mut OutBuf,
    ) -> i32 {
        guarded(err, "step", || {
            let g = (node as *mut GuestNode).as_mut().ok_or("null node")?;
            if n_inputs != g.inputs.len() || n_outputs != g.outputs.len() {
                return Err(format!(
                    "step called with {n_inputs} inputs and {n_outputs} outputs, the node has {} and {}",
                    g.inputs.len(),
                    g.outputs.len()
                ));
            }
            let ins = if n_inputs == 0 { &[][..] } else { std::slice::from_raw_parts(inputs, n_inputs) };
            for (k, inp) in ins.iter().enumerate() {
                g.fresh[k] = inp.state == INPUT_NEW;
                match inp.state {
                    INPUT_NONE => g.inputs[k] = None,
                    INPUT_NEW => {
                        let ty = g.ports.inputs[k].ty;
                        let m = ty.decode(inp.bytes.as_slice()).map_err(|e| format!("input `{}`: {e}", g.ports.inputs[k].name))?;
                        g.inputs[k] = Some(m);
                    }
                    _ => {}
                }
            }
            g.written.iter_mut().for_each(|w| *w = false);
            let mut io = GuestIo { inputs: &g.inputs, fresh: &g.fresh, outputs: &mut g.outputs, written: &mut g.written };
            let mut step_io = StepIo::new(Time::from_nanos(now_ns), tick, &mut io);
            step_io.stopping = flags & STEP_STOPPING != 0;
            g.node.step(&mut step_io).map_err(|e: NodeError| e.message)?;
            let outs = if n_outputs == 0 { &mut [][..] } else { std::slice::from_raw_parts_mut(outputs, n_outputs) };
            for (k, o) in outs.iter_mut().enumerate() {
                if g.written[k] {
                    g.outputs[k].encode_into(&mut g.encoded[k]);
                    *o = AbiOutput { bytes: Bytes::from_slice(&g.encoded[k]), written: 1 };
                } else {
                    *o = AbiOutput { bytes: Bytes::EMPTY, written: 0 };
                }
            }
            Ok(())
        })
    }

    /// `stop`.
    pub unsafe extern "C" fn stop(node: *mut c_void, err: *mut OutBuf) -> i32 {
        guarded(err, "stop", || {
            let g = (node as *mut GuestNode).as_mut().ok_or("null node")?;
            g.node.stop().map_err(|e| e.message)
        })
    }

    /// `ready_to_stop`: a panic counts as ready (the node is then stopped).
    pub unsafe extern "C" fn ready_to_stop(node: *mut c_void) -> u8 {
        let Some(g) = (node as *mut GuestNode).as_mut() else { return 1 };
        catch_unwind(AssertUnwindSafe(|| g.node.ready_to_stop() as u8)).unwrap_or(1)
    }

    /// `destroy_node`.
    pub unsafe extern "C" fn destroy_node(node: *mut c_void) {
        if !node.is_null() {
            let _ = catch_unwind(AssertUnwindSafe(|| drop(Box::from_raw(node as *mut GuestNode))));
        }
    }

    /// `create_estimator`.
    pub unsafe fn create_estimator(plugins: &[Box<dyn Plugin>], i: u32, params: Bytes, err: *mut OutBuf) -> *mut c_void {
        let mut made: *mut c_void = std::ptr::null_mut();
        guarded(err, "create_estimator", || {
            let p = plugin(plugins, i)?;
            let params = Params::from_ron(text(params, "parameters")?);
            let e: Box<dyn Estimator> = p.create_estimator(&params).map_err(|e| e.message)?;
            made = Box::into_raw(Box::new(e)) as *mut c_void;
            Ok(())
        });
        made
    }

    /// `estimate`.
    #[allow(clippy::too_many_arguments)]
    pub unsafe extern "C" fn estimate(
        est: *mut c_void,
        n: usize,
        offsets: *const f64,
        forces: *const f64,
        weights: *const f64,
        covariances: *const f64,
        out: *mut f64,
        err: *mut OutBuf,
    ) -> i32 {
        guarded(err, "estimate", || {
            let e = (est as *const Box<dyn Estimator>).as_ref().ok_or("null estimator")?;
            if n > 0 && (offsets.is_null() || forces.is_null() || weights.is_null() || covariances.is_null()) {
                return Err("null data".into());
            }
            if out.is_null() {
                return Err("null output".into());
            }
            let slice3 = |p: *const f64| -> &[[f64; 3]] {
                if n == 0 {
                    &[]
                } else {
                    std::slice::from_raw_parts(p as *const [f64; 3], n)
                }
            };
            let data = ComponentData {
                offsets: slice3(offsets),
                forces: slice3(forces),
                weights: if n == 0 { &[] } else { std::slice::from_raw_parts(weights, n) },
                covariances: if n == 0 { &[] } else { std::slice::from_raw_parts(covariances as *const [f64; 9], n) },
            };
            let k = e.estimate(&data).map_err(|e| e.0)?;
            std::ptr::copy_nonoverlapping(k.as_ptr(), out, 9);
            Ok(())
        })
    }

    /// `destroy_estimator`.
    pub unsafe extern "C" fn destroy_estimator(est: *mut c_void) {
        if !est.is_null() {
            let _ = catch_unwind(AssertUnwindSafe(|| drop(Box::from_raw(est as *mut Box<dyn Estimator>))));
        }
    }
}

/// Exports the plugins of a `cdylib` through supple's C ABI.
///
/// ```ignore
/// supple_plugin_api::export_plugin!(
///     roles: [Processor, Estimator],
///     plugins: [GainPlugin, IsotropicPlugin],
/// );
/// ```
/// Each expression is a value implementing [`crate::Plugin`]; the roles listed must
/// cover every plugin's role (the loader checks it).
#[macro_export]
macro_rules! export_plugin {
    (roles: [$($role:ident),* $(,)?], plugins: [$($plugin:expr),* $(,)?] $(,)?) => {
        #[doc(hidden)]
        fn __supple_plugins() -> &'static [::std::boxed::Box<dyn $crate::Plugin>] {
            static PLUGINS: ::std::sync::OnceLock<::std::vec::Vec<::std::boxed::Box<dyn $crate::Plugin>>> =
                ::std::sync::OnceLock::new();
            PLUGINS.get_or_init(|| ::std::vec![$(::std::boxed::Box::new($plugin) as ::std::boxed::Box<dyn $crate::Plugin>),*])
        }
        mod __supple_abi {
            use $crate::abi::*;
            use ::std::ffi::c_void;
            pub unsafe extern "C" fn describe(out: *mut OutBuf, err: *mut OutBuf) -> i32 {
                guest::describe(super::__supple_plugins(), out, err)
            }
            pub unsafe extern "C" fn ports(p: u32, params: Bytes, out: *mut OutBuf, err: *mut OutBuf) -> i32 {
                guest::ports(super::__supple_plugins(), p, params, out, err)
            }
            pub unsafe extern "C" fn create_node(p: u32, params: Bytes, ctx: *const AbiNodeContext, err: *mut OutBuf) -> *mut c_void {
                guest::create_node(super::__supple_plugins(), p, params, ctx, err)
            }
            pub unsafe extern "C" fn create_estimator(p: u32, params: Bytes, err: *mut OutBuf) -> *mut c_void {
                guest::create_estimator(super::__supple_plugins(), p, params, err)
            }
            pub static DECLARATION: PluginDeclaration = PluginDeclaration {
                abi_version: ABI_VERSION,
                roles: 0 $(| $crate::Role::$role.bit())*,
                api_version: API_VERSION.as_ptr(),
                vtable: PluginVTable {
                    describe,
                    ports,
                    create_node,
                    start: guest::start,
                    step: guest::step,
                    stop: guest::stop,
                    ready_to_stop: guest::ready_to_stop,
                    destroy_node: guest::destroy_node,
                    create_estimator,
                    estimate: guest::estimate,
                    destroy_estimator: guest::destroy_estimator,
                },
            };
        }
        #[unsafe(no_mangle)]
        #[allow(non_upper_case_globals)]
        pub static supple_plugin_declaration: &$crate::abi::PluginDeclaration = &__supple_abi::DECLARATION;
    };
}
