//! Loading plugins from shared libraries (libloading), as zenoh-flow's loader does: read
//! the one versioned declaration, refuse a version mismatch naming both versions, check
//! the declared roles, then wrap the C functions as ordinary [`Plugin`]s and [`Node`]s.

use std::ffi::c_void;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use supple_msgs::Msg;
use supple_plugin_api::abi::{self, AbiInput, AbiNodeContext, AbiOutput, Bytes, OutBuf, PluginDeclaration, PluginVTable};
use supple_plugin_api::{
    ClockKind, ComponentData, Estimator, EstimatorError, Node, NodeContext, NodeError, ParamError, Params, Plugin, PluginInfo, Ports, Role,
    StepIo,
};

/// A library that could not be loaded, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadError {
    /// The library.
    pub path: PathBuf,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for LoadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "plugin library {}: {}", self.path.display(), self.message)
    }
}

impl std::error::Error for LoadError {}

/// A loaded plugin library; kept alive as long as any of its plugins or nodes.
pub struct Library {
    /// Where it was loaded from.
    pub path: PathBuf,
    /// Its absolute path, as a model records it (a model outlives the folder its fit ran from).
    pub canonical: PathBuf,
    /// The SHA-256 of its file when it was loaded, hex.
    pub sha256: String,
    vtable: PluginVTable,
    infos: Vec<PluginInfo>,
    _lib: libloading::Library,
}

// The vtable holds plain function pointers into the library, which stays loaded.
unsafe impl Send for Library {}
unsafe impl Sync for Library {}

struct ErrText {
    buf: Vec<u8>,
    out: OutBuf,
}

impl ErrText {
    fn new() -> Self {
        let mut buf = vec![0u8; 4096];
        let out = OutBuf { ptr: buf.as_mut_ptr(), cap: buf.len(), len: 0 };
        ErrText { buf, out }
    }
    fn ptr(&mut self) -> *mut OutBuf {
        self.out.ptr = self.buf.as_mut_ptr();
        self.out.cap = self.buf.len();
        self.out.len = 0;
        &mut self.out
    }
    fn text(&self) -> String {
        let n = self.out.len.min(self.buf.len());
        String::from_utf8_lossy(&self.buf[..n]).into_owned()
    }
}

/// Calls a text query, growing the buffer while the answer does not fit.
fn query(f: impl Fn(*mut OutBuf, *mut OutBuf) -> i32) -> Result<String, String> {
    let mut cap = 16 * 1024;
    loop {
        let mut buf = vec![0u8; cap];
        let mut out = OutBuf { ptr: buf.as_mut_ptr(), cap, len: 0 };
        let mut err = ErrText::new();
        let status = f(&mut out, err.ptr());
        if status != abi::STATUS_OK {
            return Err(err.text());
        }
        if out.len <= cap {
            buf.truncate(out.len);
            return String::from_utf8(buf).map_err(|_| "the plugin answered with text that is not UTF-8".into());
        }
        if out.len > 64 << 20 {
            return Err(format!("the plugin's answer is {} bytes long, more than 64 MiB", out.len));
        }
        cap = out.len;
    }
}

/// Loads a library and checks its declaration.
pub fn load_library(path: &Path) -> Result<Library, LoadError> {
    let fail = |message: String| LoadError { path: path.to_path_buf(), message };
    // SAFETY: loading a library runs its initialisers; supple plugins are trusted code
    // the user asked for by path.
    if !path.is_file() {
        return Err(fail(format!(
            "no such file{}",
            if path.is_relative() {
                " (a `--load` path is relative to the working folder, a `plugins:` path to its file's folder)"
            } else {
                ""
            }
        )));
    }
    let sha256 = file_sha256(path).map_err(|e| fail(format!("cannot be read: {e}")))?;
    let lib = unsafe { libloading::Library::new(path) }.map_err(|e| fail(format!("cannot be loaded: {}", with_reason(&e))))?;
    let decl: *const PluginDeclaration = unsafe {
        let sym = lib
            .get::<*const *const PluginDeclaration>(abi::DECLARATION_SYMBOL)
            .map_err(|_| fail("exports no `supple_plugin_declaration`: is it a supple plugin built with `export_plugin!`?".into()))?;
        **sym
    };
    if decl.is_null() {
        return Err(fail("its declaration is null".into()));
    }
    // The ABI version is the first field in every version: read it alone first.
    let version = unsafe { std::ptr::read(decl as *const u32) };
    if version != abi::ABI_VERSION {
        return Err(fail(format!(
            "it was built for supple plugin ABI version {version} (supple-plugin-api 0.{version}.x); this supple speaks ABI version {abi} \
             (its supple-plugin-api is {}): rebuild the plugin against supple-plugin-api 0.{abi}.x",
            env_api_version(),
            abi = abi::ABI_VERSION,
        )));
    }
    let decl = unsafe { &*decl };
    let (roles, unknown) = Role::from_bits(decl.roles);
    if unknown != 0 || roles.is_empty() {
        return Err(fail(format!(
            "declares roles {:#x}; expected a non-empty set of source (1), processor (2), sink (4), estimator (8)",
            decl.roles
        )));
    }
    let vtable = decl.vtable;
    let text = query(|out, err| unsafe { (vtable.describe)(out, err) }).map_err(|e| fail(format!("describe failed: {e}")))?;
    let infos: Vec<PluginInfo> = ron::from_str(&text).map_err(|e| fail(format!("its description does not parse: {e}")))?;
    for info in &infos {
        if !roles.contains(&info.role) {
            return Err(fail(format!(
                "plugin `{}` has role {}, which the declaration does not list (it lists {})",
                info.name,
                info.role,
                roles.iter().map(|r| r.name()).collect::<Vec<_>>().join(", ")
            )));
        }
    }
    let canonical = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    Ok(Library { path: path.to_path_buf(), canonical, sha256, vtable, infos, _lib: lib })
}

/// The error with the system's reason (libloading says only "dlopen failed" and keeps
/// dlerror's text as its source).
fn with_reason(e: &libloading::Error) -> String {
    match std::error::Error::source(e) {
        Some(reason) => format!("{e}: {reason}"),
        None => e.to_string(),
    }
}

/// The SHA-256 of a file, hex: which build of a library (or which Python module) made a
/// model.
pub fn file_sha256(path: &Path) -> std::io::Result<String> {
    use sha2::Digest;
    let bytes = std::fs::read(path)?;
    Ok(sha2::Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect())
}

fn env_api_version() -> &'static str {
    std::str::from_utf8(&abi::API_VERSION[..abi::API_VERSION.len() - 1]).unwrap_or("?")
}

impl Library {
    /// The plugins the library provides.
    pub fn plugins(this: &Arc<Library>) -> Vec<LibraryPlugin> {
        (0..this.infos.len()).map(|i| LibraryPlugin { lib: this.clone(), index: i as u32 }).collect()
    }
    /// Their names.
    pub fn plugin_names(&self) -> Vec<String> {
        self.infos.iter().map(|i| i.name.clone()).collect()
    }
}

/// One plugin of a loaded library.
pub struct LibraryPlugin {
    lib: Arc<Library>,
    index: u32,
}

struct CtxStrings {
    name: String,
    out_dir: String,
    base_dir: String,
}

impl CtxStrings {
    fn new(ctx: &NodeContext) -> Self {
        CtxStrings { name: ctx.name.clone(), out_dir: ctx.out_dir.display().to_string(), base_dir: ctx.base_dir.display().to_string() }
    }
    fn abi(&self, ctx: &NodeContext) -> AbiNodeContext {
        AbiNodeContext {
            name: Bytes::from_slice(self.name.as_bytes()),
            seed: ctx.seed,
            rate_hz: ctx.rate_hz,
            clock: match ctx.clock {
                ClockKind::Sim => 0,
                ClockKind::Wall => 1,
            },
            epoch_ns: ctx.epoch.as_nanos(),
            out_dir: Bytes::from_slice(self.out_dir.as_bytes()),
            base_dir: Bytes::from_slice(self.base_dir.as_bytes()),
        }
    }
}

impl Plugin for LibraryPlugin {
    fn info(&self) -> PluginInfo {
        self.lib.infos[self.index as usize].clone()
    }
    fn ports(&self, params: &Params) -> Result<Ports, ParamError> {
        let p = params.text();
        let vt = self.lib.vtable;
        let text =
            query(|out, err| unsafe { (vt.ports)(self.index, Bytes::from_slice(p.as_bytes()), out, err) }).map_err(ParamError::new)?;
        ron::from_str(&text).map_err(|e| ParamError::new(format!("the plugin's port list does not parse: {e}")))
    }
    fn create_node(&self, params: &Params, ctx: &NodeContext) -> Result<Box<dyn Node>, NodeError> {
        let ports = self.ports(params)?;
        let p = params.text();
        let strings = CtxStrings::new(ctx);
        let actx = strings.abi(ctx);
        let mut err = ErrText::new();
        let inst = unsafe { (self.lib.vtable.create_node)(self.index, Bytes::from_slice(p.as_bytes()), &actx, err.ptr()) };
        if inst.is_null() {
            return Err(NodeError::new(err.text()));
        }
        Ok(Box::new(LibraryNode {
            lib: self.lib.clone(),
            inst,
            inputs: vec![AbiInput { bytes: Bytes::EMPTY, state: abi::INPUT_NONE }; ports.inputs.len()],
            in_bufs: vec![Vec::new(); ports.inputs.len()],
            outputs: vec![AbiOutput { bytes: Bytes::EMPTY, written: 0 }; ports.outputs.len()],
            ports,
            err,
            poisoned: false,
        }))
    }
    fn create_estimator(&self, params: &Params) -> Result<Box<dyn Estimator>, NodeError> {
        let p = params.text();
        let mut err = ErrText::new();
        let inst = unsafe { (self.lib.vtable.create_estimator)(self.index, Bytes::from_slice(p.as_bytes()), err.ptr()) };
        if inst.is_null() {
            return Err(NodeError::new(err.text()));
        }
        Ok(Box::new(LibraryEstimator { lib: self.lib.clone(), inst }))
    }
}

/// A node living in a plugin library: inputs go in as CDR, outputs come back as CDR.
struct LibraryNode {
    lib: Arc<Library>,
    inst: *mut c_void,
    ports: Ports,
    inputs: Vec<AbiInput>,
    in_bufs: Vec<Vec<u8>>,
    outputs: Vec<AbiOutput>,
    err: ErrText,
    /// Set after a panic: the plugin's state is unknown, so it is not called again.
    poisoned: bool,
}

// The instance is only touched from the thread that steps the node.
unsafe impl Send for LibraryNode {}

impl LibraryNode {
    fn status(&mut self, what: &str, status: i32) -> Result<(), NodeError> {
        match status {
            abi::STATUS_OK => Ok(()),
            abi::STATUS_PANIC => {
                self.poisoned = true;
                Err(NodeError::new(format!("{} ({})", self.err.text(), self.lib.path.display())))
            }
            _ => Err(NodeError::new(format!("{what}: {}", self.err.text()))),
        }
    }
    fn check_poison(&self) -> Result<(), NodeError> {
        if self.poisoned {
            Err(NodeError::new("the plugin panicked earlier; it is not called again"))
        } else {
            Ok(())
        }
    }
}

impl Node for LibraryNode {
    fn start(&mut self, ctx: &NodeContext) -> Result<(), NodeError> {
        self.check_poison()?;
        let strings = CtxStrings::new(ctx);
        let actx = strings.abi(ctx);
        let s = unsafe { (self.lib.vtable.start)(self.inst, &actx, self.err.ptr()) };
        self.status("start", s)
    }
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<(), NodeError> {
        self.check_poison()?;
        for k in 0..self.inputs.len() {
            self.inputs[k] = match io.input_msg(k) {
                None => AbiInput { bytes: Bytes::EMPTY, state: abi::INPUT_NONE },
                Some(m) if io.is_fresh(k) => {
                    m.encode_into(&mut self.in_bufs[k]);
                    AbiInput { bytes: Bytes::from_slice(&self.in_bufs[k]), state: abi::INPUT_NEW }
                }
                Some(_) if self.inputs[k].state == abi::INPUT_NONE => {
                    // first sight of an old message (the node started late): send it
                    let m = io.input_msg(k).expect("checked above");
                    m.encode_into(&mut self.in_bufs[k]);
                    AbiInput { bytes: Bytes::from_slice(&self.in_bufs[k]), state: abi::INPUT_NEW }
                }
                Some(_) => AbiInput { bytes: Bytes::EMPTY, state: abi::INPUT_UNCHANGED },
            };
        }
        let s = unsafe {
            (self.lib.vtable.step)(
                self.inst,
                io.now.as_nanos(),
                io.tick,
                if io.stopping { abi::STEP_STOPPING } else { 0 },
                self.inputs.as_ptr(),
                self.inputs.len(),
                self.outputs.as_mut_ptr(),
                self.outputs.len(),
                self.err.ptr(),
            )
        };
        self.status("step", s)?;
        for k in 0..self.outputs.len() {
            if self.outputs[k].written == 1 {
                let bytes = unsafe { self.outputs[k].bytes.as_slice() };
                let msg: Msg = self.ports.outputs[k]
                    .ty
                    .decode(bytes)
                    .map_err(|e| NodeError::new(format!("output `{}` from the plugin: {e}", self.ports.outputs[k].name)))?;
                io.output_msg(k)?.assign(&msg);
            }
        }
        Ok(())
    }
    fn stop(&mut self) -> Result<(), NodeError> {
        self.check_poison()?;
        let s = unsafe { (self.lib.vtable.stop)(self.inst, self.err.ptr()) };
        self.status("stop", s)
    }
    fn ready_to_stop(&self) -> bool {
        self.poisoned || unsafe { (self.lib.vtable.ready_to_stop)(self.inst) } != 0
    }
}

impl Drop for LibraryNode {
    fn drop(&mut self) {
        unsafe { (self.lib.vtable.destroy_node)(self.inst) }
    }
}

struct LibraryEstimator {
    lib: Arc<Library>,
    inst: *mut c_void,
}

// Estimators are stateless at the boundary; calls are serialised by `&self` use per thread.
unsafe impl Send for LibraryEstimator {}
unsafe impl Sync for LibraryEstimator {}

impl Estimator for LibraryEstimator {
    fn estimate(&self, data: &ComponentData<'_>) -> Result<[f64; 9], EstimatorError> {
        let n = data.check()?;
        let mut out = [0.0; 9];
        let mut err = ErrText::new();
        let s = unsafe {
            (self.lib.vtable.estimate)(
                self.inst,
                n,
                data.offsets.as_ptr() as *const f64,
                data.forces.as_ptr() as *const f64,
                data.weights.as_ptr(),
                data.covariances.as_ptr() as *const f64,
                out.as_mut_ptr(),
                err.ptr(),
            )
        };
        if s != abi::STATUS_OK {
            return Err(EstimatorError(err.text()));
        }
        // no NaN passes even where this estimator is used without the contract's wrapper
        supple_plugin_api::check_finite(&out).map_err(|e| EstimatorError(e.0))?;
        Ok(out)
    }
}

impl Drop for LibraryEstimator {
    fn drop(&mut self) {
        unsafe { (self.lib.vtable.destroy_estimator)(self.inst) }
    }
}
