//! Shared by the FMU integration tests: locating the cdylib that cargo built for this test
//! run, packaging it as an .fmu, and a typed handle on its C functions with a logger that
//! collects the FMU's messages.
#![allow(dead_code, non_snake_case)]

use fmi_rs::fmi2::types::*;
use gearpair_fmu::{docs, variables, xml};
use std::ffi::{CStr, CString, c_void};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The `gearpair` cdylib of this build: `target/<profile>/deps/libspur_gear_pair_cdylib.so`, next to
/// the test executable. rustc writes it in the same invocation as the rlib that the test
/// links, so it is never stale (the copy in `target/<profile>/` is only refreshed by
/// `cargo build`).
pub fn cdylib_path() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let deps = exe.parent().expect("target/<profile>/deps/<test>");
    let lib = deps.join(format!(
        "libspur_gear_pair_cdylib{}",
        fmi_rs::SHARED_LIBRARY_EXTENSION
    ));
    assert!(
        lib.exists(),
        "{} not found: cargo builds it with the library (crate-type cdylib)",
        lib.display()
    );
    lib
}

/// Lays out the FMU of this build unzipped in `<dir>/stage` (as fmu-build does) and
/// returns that directory.
pub fn stage_fmu(dir: &Path) -> PathBuf {
    let stage = dir.join("stage");
    let bin = stage.join("binaries").join(fmi_rs::fmi2::PLATFORM);
    std::fs::create_dir_all(&bin).unwrap();
    std::fs::create_dir_all(stage.join("documentation")).unwrap();
    std::fs::write(stage.join("modelDescription.xml"), xml::model_description()).unwrap();
    std::fs::write(stage.join("documentation/index.html"), docs::index_html()).unwrap();
    std::fs::copy(
        cdylib_path(),
        bin.join(format!("SpurGearPair{}", fmi_rs::SHARED_LIBRARY_EXTENSION)),
    )
    .unwrap();
    stage
}

/// Packages the FMU of this build as `<dir>/SpurGearPair.fmu` and returns its path.
/// (Slow in debug builds: the unoptimised deflate compresses a 40 MB debug binary.)
pub fn package_fmu(dir: &Path) -> PathBuf {
    let stage = stage_fmu(dir);
    let fmu = dir.join("SpurGearPair.fmu");
    fmi_rs::zip::create_zip_archive(&stage, &fmu).unwrap();
    fmu
}

pub fn vr(name: &str) -> u32 {
    variables::by_name(name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .vr
}

/// Messages the FMU logged: (status, category, message).
pub type Log = Mutex<Vec<(fmi2Status, String, String)>>;

/// The logger handed to the FMU. It is not C-variadic (Rust cannot define such functions);
/// the FMU passes no variadic arguments, so the call is the same on the C ABIs we run on.
pub unsafe extern "C" fn collect_log(
    env: fmi2ComponentEnvironment,
    _name: fmi2String,
    status: fmi2Status,
    category: fmi2String,
    message: fmi2String,
) {
    let s = |p: fmi2String| {
        if p.is_null() {
            String::new()
        } else {
            // SAFETY: the FMU passes NUL-terminated strings.
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    if !env.is_null() {
        // SAFETY: env is the `Log` that `Api::instantiate` passed.
        let log = unsafe { &*(env as *const Log) };
        // The FMU escapes '%' for printf-style loggers; this logger does not format.
        let msg = s(message).replace("%%", "%");
        log.lock().unwrap().push((status, s(category), msg));
    }
}

macro_rules! api {
    ($($name:ident: $ty:ident),* $(,)?) => {
        /// The FMU's functions, resolved from the shared library with libloading.
        pub struct Api {
            _lib: libloading::Library,
            $(pub $name: $ty,)*
        }

        impl Api {
            pub fn load(path: &Path) -> Api {
                // SAFETY: our own FMU binary; the types are the FMI 2.0 signatures.
                unsafe {
                    let lib = libloading::Library::new(path).unwrap();
                    $(let $name: $ty = *lib
                        .get::<$ty>(concat!(stringify!($name), "\0").as_bytes())
                        .unwrap();)*
                    Api { _lib: lib, $($name,)* }
                }
            }
        }
    };
}

api! {
    fmi2GetTypesPlatform: fmi2GetTypesPlatformTYPE,
    fmi2GetVersion: fmi2GetVersionTYPE,
    fmi2SetDebugLogging: fmi2SetDebugLoggingTYPE,
    fmi2Instantiate: fmi2InstantiateTYPE,
    fmi2FreeInstance: fmi2FreeInstanceTYPE,
    fmi2SetupExperiment: fmi2SetupExperimentTYPE,
    fmi2EnterInitializationMode: fmi2EnterInitializationModeTYPE,
    fmi2ExitInitializationMode: fmi2ExitInitializationModeTYPE,
    fmi2Terminate: fmi2TerminateTYPE,
    fmi2Reset: fmi2ResetTYPE,
    fmi2GetReal: fmi2GetRealTYPE,
    fmi2GetInteger: fmi2GetIntegerTYPE,
    fmi2GetBoolean: fmi2GetBooleanTYPE,
    fmi2GetString: fmi2GetStringTYPE,
    fmi2SetReal: fmi2SetRealTYPE,
    fmi2SetInteger: fmi2SetIntegerTYPE,
    fmi2SetBoolean: fmi2SetBooleanTYPE,
    fmi2SetString: fmi2SetStringTYPE,
    fmi2GetFMUstate: fmi2GetFMUstateTYPE,
    fmi2SetFMUstate: fmi2SetFMUstateTYPE,
    fmi2FreeFMUstate: fmi2FreeFMUstateTYPE,
    fmi2SerializedFMUstateSize: fmi2SerializedFMUstateSizeTYPE,
    fmi2SerializeFMUstate: fmi2SerializeFMUstateTYPE,
    fmi2DeSerializeFMUstate: fmi2DeSerializeFMUstateTYPE,
    fmi2GetDirectionalDerivative: fmi2GetDirectionalDerivativeTYPE,
    fmi2SetRealInputDerivatives: fmi2SetRealInputDerivativesTYPE,
    fmi2GetRealOutputDerivatives: fmi2GetRealOutputDerivativesTYPE,
    fmi2DoStep: fmi2DoStepTYPE,
    fmi2CancelStep: fmi2CancelStepTYPE,
    fmi2GetStatus: fmi2GetStatusTYPE,
    fmi2GetRealStatus: fmi2GetRealStatusTYPE,
    fmi2GetIntegerStatus: fmi2GetIntegerStatusTYPE,
    fmi2GetBooleanStatus: fmi2GetBooleanStatusTYPE,
    fmi2GetStringStatus: fmi2GetStringStatusTYPE,
}

/// One instance with its own message log. Freed on drop.
pub struct Fmu<'a> {
    pub api: &'a Api,
    pub c: fmi2Component,
    pub log: Box<Log>,
    _callbacks: Box<fmi2CallbackFunctions>,
}

impl Api {
    /// `fmi2Instantiate` with the right GUID and a collecting logger.
    pub fn instantiate(&self, name: &str) -> Fmu<'_> {
        self.try_instantiate(name, fmi2Type::CoSimulation, &xml::guid(), None)
            .unwrap_or_else(|log| panic!("fmi2Instantiate returned NULL: {log:?}"))
    }

    /// `fmi2Instantiate` with the given arguments; the log on failure.
    pub fn try_instantiate(
        &self,
        name: &str,
        kind: fmi2Type,
        guid: &str,
        resources: Option<&str>,
    ) -> Result<Fmu<'_>, Vec<String>> {
        let log: Box<Log> = Box::new(Mutex::new(vec![]));
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: collect_log,
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: &*log as *const Log as *mut c_void,
        });
        let name = CString::new(name).unwrap();
        let guid = CString::new(guid).unwrap();
        let res = resources.map(|r| CString::new(r).unwrap());
        // SAFETY: valid strings and callbacks that outlive the instance.
        let c = unsafe {
            (self.fmi2Instantiate)(
                name.as_ptr(),
                kind,
                guid.as_ptr(),
                res.as_ref().map_or(std::ptr::null(), |r| r.as_ptr()),
                &*callbacks,
                0,
                0,
            )
        };
        if c.is_null() {
            let msgs = log.lock().unwrap().iter().map(|m| m.2.clone()).collect();
            Err(msgs)
        } else {
            Ok(Fmu {
                api: self,
                c,
                log,
                _callbacks: callbacks,
            })
        }
    }
}

impl Drop for Fmu<'_> {
    fn drop(&mut self) {
        // SAFETY: our instance.
        unsafe { (self.api.fmi2FreeInstance)(self.c) };
    }
}

impl Fmu<'_> {
    pub fn messages(&self) -> Vec<String> {
        self.log
            .lock()
            .unwrap()
            .iter()
            .map(|m| m.2.clone())
            .collect()
    }

    pub fn last_message(&self) -> String {
        self.messages().last().cloned().unwrap_or_default()
    }

    pub fn clear_log(&self) {
        self.log.lock().unwrap().clear();
    }

    pub fn setup(&self, start: f64, stop: Option<f64>) -> fmi2Status {
        // SAFETY: our instance.
        unsafe {
            (self.api.fmi2SetupExperiment)(
                self.c,
                0,
                0.0,
                start,
                stop.is_some() as i32,
                stop.unwrap_or(0.0),
            )
        }
    }

    pub fn enter_init(&self) -> fmi2Status {
        // SAFETY: our instance.
        unsafe { (self.api.fmi2EnterInitializationMode)(self.c) }
    }

    pub fn exit_init(&self) -> fmi2Status {
        // SAFETY: our instance.
        unsafe { (self.api.fmi2ExitInitializationMode)(self.c) }
    }

    /// setupExperiment(0) + enter + exit, asserting OK.
    pub fn initialize(&self) {
        assert_eq!(self.setup(0.0, None), fmi2Status::Ok);
        assert_eq!(self.enter_init(), fmi2Status::Ok);
        let s = self.exit_init();
        assert_eq!(s, fmi2Status::Ok, "{:?}", self.messages());
    }

    pub fn do_step(&self, t: f64, h: f64) -> fmi2Status {
        // SAFETY: our instance.
        unsafe { (self.api.fmi2DoStep)(self.c, t, h, 0) }
    }

    pub fn set_real(&self, names: &[&str], values: &[f64]) -> fmi2Status {
        let vrs: Vec<u32> = names.iter().map(|n| vr(n)).collect();
        // SAFETY: arrays of equal length.
        unsafe { (self.api.fmi2SetReal)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }

    pub fn set_integer(&self, names: &[&str], values: &[i32]) -> fmi2Status {
        let vrs: Vec<u32> = names.iter().map(|n| vr(n)).collect();
        // SAFETY: arrays of equal length.
        unsafe { (self.api.fmi2SetInteger)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }

    pub fn get_real_vrs(&self, vrs: &[u32]) -> Result<Vec<f64>, fmi2Status> {
        let mut out = vec![0.0; vrs.len()];
        // SAFETY: arrays of equal length.
        let s =
            unsafe { (self.api.fmi2GetReal)(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        if s == fmi2Status::Ok { Ok(out) } else { Err(s) }
    }

    pub fn get_real(&self, name: &str) -> f64 {
        self.get_real_vrs(&[vr(name)])
            .unwrap_or_else(|s| panic!("getReal({name}) = {s:?}: {:?}", self.messages()))[0]
    }

    pub fn get_integer(&self, name: &str) -> i32 {
        let mut out = [0];
        let v = [vr(name)];
        // SAFETY: arrays of length 1.
        let s = unsafe { (self.api.fmi2GetInteger)(self.c, v.as_ptr(), 1, out.as_mut_ptr()) };
        assert_eq!(s, fmi2Status::Ok, "{:?}", self.messages());
        out[0]
    }

    /// Every Real variable, in value-reference order.
    pub fn all_reals(&self) -> Vec<f64> {
        let vrs: Vec<u32> = variables::VARIABLES
            .iter()
            .filter(|v| v.var_type() == variables::VarType::Real)
            .map(|v| v.vr)
            .collect();
        self.get_real_vrs(&vrs)
            .unwrap_or_else(|s| panic!("getReal = {s:?}: {:?}", self.messages()))
    }

    /// Steps from the current time `t0` by `n` steps of `h`; returns the final time.
    pub fn run(&self, t0: f64, h: f64, n: usize) -> f64 {
        let mut t = t0;
        for _ in 0..n {
            let s = self.do_step(t, h);
            assert_eq!(
                s,
                fmi2Status::Ok,
                "doStep at t = {t}: {:?}",
                self.messages()
            );
            t += h;
        }
        t
    }

    pub fn get_state(&self) -> fmi2FMUstate {
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: our instance, out-pointer.
        let st = unsafe { (self.api.fmi2GetFMUstate)(self.c, &mut s) };
        assert_eq!(st, fmi2Status::Ok, "{:?}", self.messages());
        s
    }

    pub fn set_state(&self, s: fmi2FMUstate) -> fmi2Status {
        // SAFETY: our instance.
        unsafe { (self.api.fmi2SetFMUstate)(self.c, s) }
    }

    pub fn free_state(&self, mut s: fmi2FMUstate) {
        // SAFETY: our instance.
        let st = unsafe { (self.api.fmi2FreeFMUstate)(self.c, &mut s) };
        assert_eq!(st, fmi2Status::Ok);
        assert!(s.is_null());
    }

    pub fn serialize(&self, s: fmi2FMUstate) -> Vec<u8> {
        let mut n = 0usize;
        // SAFETY: our instance and state.
        unsafe {
            assert_eq!(
                (self.api.fmi2SerializedFMUstateSize)(self.c, s, &mut n),
                fmi2Status::Ok
            );
            let mut buf = vec![0u8; n];
            let st = (self.api.fmi2SerializeFMUstate)(self.c, s, buf.as_mut_ptr(), n);
            assert_eq!(st, fmi2Status::Ok, "{:?}", self.messages());
            buf
        }
    }

    /// The FMU's time, read from a serialised FMU state (docs/fmu.md, "FMU state": the
    /// f64 after the phase at offset 48). The FMU has no `time` variable, and
    /// fmi2GetRealStatus(fmi2LastSuccessfulTime) answers only after initialisation; FMU
    /// states can be taken in every state.
    pub fn time(&self) -> f64 {
        let s = self.get_state();
        let b = self.serialize(s);
        self.free_state(s);
        f64::from_le_bytes(b[52..60].try_into().unwrap())
    }

    pub fn deserialize(&self, bytes: &[u8]) -> Result<fmi2FMUstate, fmi2Status> {
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: our instance; buffer of bytes.len() bytes.
        let st = unsafe {
            (self.api.fmi2DeSerializeFMUstate)(self.c, bytes.as_ptr(), bytes.len(), &mut s)
        };
        if st == fmi2Status::Ok { Ok(s) } else { Err(st) }
    }
}
