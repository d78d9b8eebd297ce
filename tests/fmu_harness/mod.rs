//! Shared by the hardening tests (conformance, bad arguments, state corruption, random
//! sequences, threads): reading and patching the documented serialised-state layout
//! (docs/fmu.md, "FMU state"), and reaching every state of the Co-Simulation state
//! machine through the C ABI.
#![allow(dead_code)]

pub mod sequence;

use crate::fmu_common::{Fmu, vr};
use fmi_rs::fmi2::types::*;

/// Header length of serialised-state layout 2.
pub const HEADER_LEN: usize = 48;
pub const OFF_VERSION: usize = 8;
pub const OFF_FLAGS: usize = 12;
pub const OFF_TOTAL: usize = 16;
pub const OFF_INTERFACE: usize = 24;
pub const OFF_PARAMS_FP: usize = 32;
pub const OFF_CHECKSUM: usize = 40;
/// The phase code is the first u32 of the body.
pub const OFF_PHASE: usize = HEADER_LEN;

/// Phase codes as the layout stores them (docs/fmu.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum St {
    Instantiated = 1,
    InitializationMode = 2,
    StepComplete = 4,
    StepFailed = 16,
    Terminated = 64,
    Error = 128,
}

pub const ALL_STATES: [St; 6] = [
    St::Instantiated,
    St::InitializationMode,
    St::StepComplete,
    St::StepFailed,
    St::Terminated,
    St::Error,
];

/// The envelope's checksum: the layer's own function, not a copy.
pub use fmi_layer::codec::fnv1a_64;

pub fn u32_at(b: &[u8], off: usize) -> u32 {
    u32::from_le_bytes(b[off..off + 4].try_into().unwrap())
}

pub fn u64_at(b: &[u8], off: usize) -> u64 {
    u64::from_le_bytes(b[off..off + 8].try_into().unwrap())
}

/// Recomputes the body checksum after a patch (so that the patch, not the checksum, is
/// what the FMU has to catch).
pub fn reseal(b: &mut [u8]) {
    let total = u64_at(b, OFF_TOTAL) as usize;
    let sum = fnv1a_64(&b[HEADER_LEN..total.min(b.len())]);
    b[OFF_CHECKSUM..OFF_CHECKSUM + 8].copy_from_slice(&sum.to_le_bytes());
}

/// The state machine state of an instance, read from its serialised FMU state (the only
/// window the C API gives on it).
pub fn phase_of(fmu: &Fmu) -> u32 {
    let s = fmu.get_state();
    let b = fmu.serialize(s);
    fmu.free_state(s);
    u32_at(&b, OFF_PHASE)
}

/// Brings a fresh instance into `st` the way a master would, except StepFailed: the FMU
/// never returns fmi2Discard, so it never enters StepFailed by itself; that state is
/// reached by restoring a (re-sealed) serialised state of a step-complete instance with
/// the phase code patched to StepFailed.
pub fn reach(fmu: &Fmu, st: St) {
    match st {
        St::Instantiated => {}
        St::InitializationMode => {
            assert_eq!(fmu.setup(0.0, None), fmi2Status::Ok);
            assert_eq!(fmu.enter_init(), fmi2Status::Ok);
        }
        St::StepComplete => {
            fmu.initialize();
            assert_eq!(fmu.do_step(0.0, 1e-4), fmi2Status::Ok);
        }
        St::StepFailed => {
            reach(fmu, St::StepComplete);
            let s = fmu.get_state();
            let mut b = fmu.serialize(s);
            fmu.free_state(s);
            b[OFF_PHASE..OFF_PHASE + 4].copy_from_slice(&(St::StepFailed as u32).to_le_bytes());
            reseal(&mut b);
            let d = fmu
                .deserialize(&b)
                .unwrap_or_else(|e| panic!("{e:?}: {:?}", fmu.messages()));
            assert_eq!(fmu.set_state(d), fmi2Status::Ok);
            fmu.free_state(d);
        }
        St::Terminated => {
            reach(fmu, St::StepComplete);
            // SAFETY: a live instance.
            assert_eq!(unsafe { (fmu.api.fmi2Terminate)(fmu.c) }, fmi2Status::Ok);
        }
        St::Error => {
            // A real model failure: an absurdly small pinion mass makes the integrator's
            // step size underflow on the first step.
            assert_eq!(fmu.set_real(&["mass_pinion"], &[1e-300]), fmi2Status::Ok);
            fmu.initialize();
            assert_eq!(fmu.do_step(0.0, 1e-4), fmi2Status::Error);
            let msgs = fmu.messages();
            assert!(msgs.iter().any(|m| m.contains("integration")), "{msgs:?}");
        }
    }
    assert_eq!(
        phase_of(fmu),
        st as u32,
        "reach({st:?}): {:?}",
        fmu.messages()
    );
    fmu.clear_log();
}

/// Value references of every Real variable.
pub fn real_vrs() -> Vec<u32> {
    gearpair_fmu::variables::VARIABLES
        .iter()
        .filter(|v| v.var_type() == gearpair_fmu::variables::VarType::Real)
        .map(|v| v.vr)
        .collect()
}

pub fn contains(msgs: &[String], needle: &str) -> bool {
    msgs.iter().any(|m| m.contains(needle))
}

pub fn vr_of(name: &str) -> u32 {
    vr(name)
}

// ---------------------------------------------------------------------------------------
// A raw logger: records the exact bytes the FMU passes (instance name, category, message
// as a printf format string), so that tests can check names byte for byte and that every
// message is printf-safe.
// ---------------------------------------------------------------------------------------

use std::ffi::{CStr, c_void};
use std::sync::Mutex;

#[derive(Debug, Clone)]
pub struct RawMsg {
    pub name: Vec<u8>,
    pub status: fmi2Status,
    pub category: Vec<u8>,
    /// The format string as passed (every literal '%' must be doubled).
    pub format: Vec<u8>,
}

impl RawMsg {
    /// The text a printf-style logger prints.
    pub fn printed(&self) -> String {
        String::from_utf8_lossy(&self.format).replace("%%", "%")
    }
}

pub type RawLog = Mutex<Vec<RawMsg>>;

/// # Safety
/// Called by the FMU with `env` = a `RawLog` and NUL-terminated strings.
pub unsafe extern "C" fn raw_logger(
    env: fmi2ComponentEnvironment,
    name: fmi2String,
    status: fmi2Status,
    category: fmi2String,
    message: fmi2String,
) {
    let bytes = |p: fmi2String| {
        if p.is_null() {
            b"<NULL>".to_vec()
        } else {
            // SAFETY: NUL-terminated.
            unsafe { CStr::from_ptr(p) }.to_bytes().to_vec()
        }
    };
    if env.is_null() {
        return;
    }
    // SAFETY: env is the RawLog given at instantiation.
    let log = unsafe { &*(env as *const RawLog) };
    log.lock().unwrap().push(RawMsg {
        name: bytes(name),
        status,
        category: bytes(category),
        format: bytes(message),
    });
}

/// True when `format` has no conversion specifier: every '%' is one of a "%%" pair.
pub fn printf_safe(format: &[u8]) -> bool {
    let mut i = 0;
    while i < format.len() {
        if format[i] == b'%' {
            if format.get(i + 1) != Some(&b'%') {
                return false;
            }
            i += 2;
        } else {
            i += 1;
        }
    }
    true
}

/// Callbacks with the raw logger, kept alive as long as the instance.
pub struct RawCallbacks {
    pub log: Box<RawLog>,
    pub cb: Box<fmi2CallbackFunctions>,
}

impl RawCallbacks {
    pub fn new() -> RawCallbacks {
        let log: Box<RawLog> = Box::new(Mutex::new(vec![]));
        let cb = Box::new(fmi2CallbackFunctions {
            logger: raw_logger,
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: &*log as *const RawLog as *mut c_void,
        });
        RawCallbacks { log, cb }
    }

    pub fn messages(&self) -> Vec<RawMsg> {
        self.log.lock().unwrap().clone()
    }

    /// Asserts that every message so far is printf-safe and names `name`.
    pub fn check_all(&self, name: &[u8]) {
        for m in self.messages() {
            assert!(printf_safe(&m.format), "not printf-safe: {m:?}");
            assert_eq!(m.name, name, "instance name in {m:?}");
        }
    }
}

impl Default for RawCallbacks {
    fn default() -> Self {
        RawCallbacks::new()
    }
}
