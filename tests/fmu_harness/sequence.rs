//! Random FMI call sequences decoded from bytes, run against the FMU with invariants
//! checked after every call. One interpreter for three drivers:
//! - `tests/fmu/random_sequences.rs`: proptest, a few thousand sequences through the cdylib;
//! - `fuzz/fuzz_targets/call_sequence.rs`: libFuzzer (cargo-fuzz, nightly), in-process;
//! - `examples/fmu_fuzz.rs`: a long randomised run on the stable toolchain.
//!
//! Invariants (a violation panics with the sequence so far):
//! 1. nothing crashes and no panic escapes (an escaping panic aborts the process);
//! 2. after fmi2DoStep returns fmi2OK, every Real variable reads back finite, and every
//!    fmi2GetReal that returns fmi2OK gives finite values;
//! 3. every fmi2Error on a live instance is logged (unless the sequence switched error
//!    logging off), and every message is printf-safe;
//! 4. a call the standard does not allow in the instance's state returns fmi2Error,
//!    logs "Illegal call sequence" and leaves the state unchanged.
//!
//! Standalone (no `crate::` paths): the fuzz crate and the example include this file with
//! `#[path]`.
// `x % n == 0` on decoded bytes reads as "one in n", which is the point here.
#![allow(
    dead_code,
    non_snake_case,
    clippy::missing_safety_doc,
    clippy::manual_is_multiple_of
)]

use fmi_rs::fmi2::types::*;
use std::ffi::{CStr, c_char, c_int, c_void};
use std::sync::Mutex;

// ---------------------------------------------------------------------------------------
// The function table (enum arguments as int, so that any value can be passed)
// ---------------------------------------------------------------------------------------

pub type Instantiate = unsafe extern "C" fn(
    fmi2String,
    c_int,
    fmi2String,
    fmi2String,
    *const fmi2CallbackFunctions,
    fmi2Boolean,
    fmi2Boolean,
) -> fmi2Component;
type Status<T> = unsafe extern "C" fn(fmi2Component, c_int, *mut T) -> fmi2Status;

macro_rules! table {
    ($($name:ident: $ty:ty),* $(,)?) => {
        /// The FMU's exported functions.
        #[derive(Clone, Copy)]
        pub struct Fns { $(pub $name: $ty,)* }

        impl Fns {
            /// Resolves every function with `get` (symbol name with a trailing NUL → address).
            ///
            /// # Safety
            /// `get` returns addresses of functions with the FMI 2.0 signatures.
            pub unsafe fn resolve(get: impl Fn(&[u8]) -> *const c_void) -> Fns {
                // SAFETY: the caller's contract; the types are the FMI 2.0 signatures.
                unsafe {
                    Fns {$($name: {
                        let p = get(concat!(stringify!($name), "\0").as_bytes());
                        assert!(!p.is_null(), concat!(stringify!($name), " not found"));
                        std::mem::transmute::<*const c_void, $ty>(p)
                    },)*}
                }
            }

            /// The functions of the `gearpair` library linked into this program (the same
            /// code as the cdylib; used where the process is instrumented as a whole:
            /// libFuzzer, valgrind).
            pub fn in_process() -> Fns {
                // SAFETY: the library declares its own FMI C types with the layout of
                // fmi-rs's (its unit test `c_types_match_fmi_rs`), so each exported
                // function has the ABI of the fmi-rs function type it is cast to.
                Fns {$($name: unsafe {
                    std::mem::transmute::<*const c_void, $ty>(
                        gearpair_fmu::functions::$name as *const c_void,
                    )
                },)*}
            }
        }
    };
}

table! {
    fmi2Instantiate: Instantiate,
    fmi2FreeInstance: fmi2FreeInstanceTYPE,
    fmi2SetDebugLogging: fmi2SetDebugLoggingTYPE,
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
    fmi2GetStatus: Status<fmi2Status>,
    fmi2GetRealStatus: Status<fmi2Real>,
    fmi2GetIntegerStatus: Status<fmi2Integer>,
    fmi2GetBooleanStatus: Status<fmi2Boolean>,
    fmi2GetStringStatus: Status<fmi2String>,
}

// ---------------------------------------------------------------------------------------
// What the interpreter needs to know about the FMU (kept independent of its internals)
// ---------------------------------------------------------------------------------------

/// The interface the sequences use: GUID and, per type, the value references.
#[derive(Clone)]
pub struct Model {
    pub guid: std::ffi::CString,
    /// (value reference, start value) of every Real variable.
    pub reals: Vec<(u32, f64)>,
    pub integers: Vec<(u32, i32)>,
    pub booleans: Vec<u32>,
    /// One past the largest value reference.
    pub n_vr: u32,
}

/// The phase code in a serialised FMU state (docs/fmu.md, "FMU state": offset 48).
fn phase_in(buf: &[u8]) -> u32 {
    u32::from_le_bytes(buf[48..52].try_into().unwrap())
}

/// The FMU's time in a serialised FMU state (the f64 after the phase): the FMU has no
/// `time` variable.
fn time_in(buf: &[u8]) -> f64 {
    f64::from_le_bytes(buf[52..60].try_into().unwrap())
}

impl Model {
    /// From the FMU's variable table.
    pub fn new() -> Model {
        use gearpair_fmu::variables::{Start, VARIABLES, VarType};
        let mut m = Model {
            guid: std::ffi::CString::new(gearpair_fmu::xml::guid()).unwrap(),
            reals: vec![],
            integers: vec![],
            booleans: vec![],
            n_vr: VARIABLES.len() as u32 + gearpair_fmu::variables::FIRST_VR,
        };
        for v in VARIABLES.iter() {
            match v.var_type() {
                VarType::Real => {
                    let start = match v.start() {
                        Some(Start::Real(x)) => x,
                        _ => 1.0,
                    };
                    m.reals.push((v.vr, start));
                }
                VarType::Integer => {
                    let start = match v.start() {
                        Some(Start::Integer(i)) => i,
                        _ => 0,
                    };
                    m.integers.push((v.vr, start));
                }
                VarType::Boolean => m.booleans.push(v.vr),
            }
        }
        m
    }
}

impl Default for Model {
    fn default() -> Self {
        Model::new()
    }
}

/// Phase codes of the serialised state (docs/fmu.md).
pub mod phase {
    pub const INSTANTIATED: u32 = 1;
    pub const INIT: u32 = 2;
    pub const STEP_COMPLETE: u32 = 4;
    pub const STEP_FAILED: u32 = 16;
    pub const TERMINATED: u32 = 64;
    pub const ERROR: u32 = 128;
}

/// The standard's table (FMI 2.0.4, 4.2.4) for the functions the sequences call.
fn legal(f: &str, ph: u32) -> bool {
    use phase::*;
    let any = true;
    let not_inst = ph != INSTANTIATED;
    let settable = matches!(ph, INSTANTIATED | INIT | STEP_COMPLETE);
    match f {
        "SetDebugLogging"
        | "Reset"
        | "GetFMUstate"
        | "SetFMUstate"
        | "FreeFMUstate"
        | "SerializedFMUstateSize"
        | "SerializeFMUstate"
        | "DeSerializeFMUstate" => any,
        "SetupExperiment" | "EnterInitializationMode" => ph == INSTANTIATED,
        "ExitInitializationMode" => ph == INIT,
        "Terminate" => matches!(ph, STEP_COMPLETE | STEP_FAILED),
        "GetReal" | "GetInteger" | "GetBoolean" | "GetString" | "GetDirectionalDerivative" => {
            not_inst
        }
        "SetReal" | "SetInteger" | "SetBoolean" | "SetString" | "SetRealInputDerivatives" => {
            settable
        }
        "GetRealOutputDerivatives" => {
            matches!(ph, STEP_COMPLETE | STEP_FAILED | TERMINATED | ERROR)
        }
        "DoStep" => ph == STEP_COMPLETE,
        "CancelStep" => false,
        "GetStatus" | "GetRealStatus" | "GetIntegerStatus" | "GetBooleanStatus"
        | "GetStringStatus" => matches!(ph, STEP_COMPLETE | STEP_FAILED | TERMINATED),
        _ => any,
    }
}

// ---------------------------------------------------------------------------------------
// Logging
// ---------------------------------------------------------------------------------------

#[derive(Default)]
pub struct Log {
    /// (status, printf-safe?, text)
    pub msgs: Mutex<Vec<(fmi2Status, bool, String)>>,
}

fn printf_safe(b: &[u8]) -> bool {
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            if b.get(i + 1) != Some(&b'%') {
                return false;
            }
            i += 2;
        } else {
            i += 1;
        }
    }
    true
}

unsafe extern "C" fn logger(
    env: fmi2ComponentEnvironment,
    _name: fmi2String,
    status: fmi2Status,
    _category: fmi2String,
    message: fmi2String,
) {
    if env.is_null() || message.is_null() {
        return;
    }
    // SAFETY: env is the Log of the instance; message is NUL-terminated.
    let (log, m) = unsafe { (&*(env as *const Log), CStr::from_ptr(message).to_bytes()) };
    let text = String::from_utf8_lossy(m).replace("%%", "%");
    log.msgs
        .lock()
        .unwrap()
        .push((status, printf_safe(m), text));
}

// ---------------------------------------------------------------------------------------
// Byte source
// ---------------------------------------------------------------------------------------

pub struct Bytes<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Bytes<'a> {
    pub fn new(data: &'a [u8]) -> Self {
        Bytes { data, pos: 0 }
    }
    pub fn is_empty(&self) -> bool {
        self.pos >= self.data.len()
    }
    fn u8(&mut self) -> u8 {
        let b = self.data.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        b
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes([self.u8(), self.u8(), self.u8(), self.u8()])
    }
    fn f64_raw(&mut self) -> f64 {
        let mut b = [0u8; 8];
        for x in &mut b {
            *x = self.u8();
        }
        f64::from_le_bytes(b)
    }
    fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        xs[self.u8() as usize % xs.len()]
    }
}

// ---------------------------------------------------------------------------------------
// The interpreter
// ---------------------------------------------------------------------------------------

const SLOTS: usize = 2;
const STATE_SLOTS: usize = 3;

struct Slot {
    c: fmi2Component,
    /// The handle is live (not freed).
    live: bool,
    log: Box<Log>,
    _cb: Box<fmi2CallbackFunctions>,
    errors_logged: bool,
    states: [fmi2FMUstate; STATE_SLOTS],
}

/// Counts of what a run did (for the drivers' reports).
#[derive(Debug, Default, Clone, Copy)]
pub struct Stats {
    pub sequences: u64,
    pub calls: u64,
    pub ok: u64,
    pub errors: u64,
    pub illegal: u64,
    pub steps_ok: u64,
    pub instances: u64,
    /// Calls that hit a panic inside the FMU (caught at its C boundary, reported as
    /// "internal error"): not an invariant violation for a master, but a bug.
    pub internal_errors: u64,
}

impl Stats {
    pub fn add(&mut self, o: &Stats) {
        self.sequences += o.sequences;
        self.calls += o.calls;
        self.ok += o.ok;
        self.errors += o.errors;
        self.illegal += o.illegal;
        self.steps_ok += o.steps_ok;
        self.instances += o.instances;
        self.internal_errors += o.internal_errors;
    }
}

pub struct Runner<'a> {
    fns: &'a Fns,
    model: &'a Model,
    slots: Vec<Option<Slot>>,
    buffers: Vec<Vec<u8>>,
    trace: Vec<String>,
    pub stats: Stats,
}

impl Drop for Runner<'_> {
    fn drop(&mut self) {
        // Free what is still live (states go with their instance).
        for s in self.slots.iter_mut().flatten() {
            if s.live {
                // SAFETY: a live instance of this runner.
                unsafe { (self.fns.fmi2FreeInstance)(s.c) };
                s.live = false;
            }
        }
    }
}

fn reals(model: &Model) -> Vec<u32> {
    model.reals.iter().map(|r| r.0).collect()
}

impl<'a> Runner<'a> {
    pub fn new(fns: &'a Fns, model: &'a Model) -> Self {
        Runner {
            fns,
            model,
            slots: (0..SLOTS).map(|_| None).collect(),
            buffers: vec![],
            trace: vec![],
            stats: Stats::default(),
        }
    }

    /// The calls made so far, one line each.
    pub fn trace(&self) -> &[String] {
        &self.trace
    }

    fn fail(&self, what: &str) -> ! {
        panic!(
            "invariant violated: {what}\nsequence:\n  {}",
            self.trace.join("\n  ")
        );
    }

    fn instantiate(&mut self, k: usize, b: &mut Bytes) {
        if let Some(s) = &self.slots[k]
            && s.live
        {
            return;
        }
        let log: Box<Log> = Box::default();
        let cb = Box::new(fmi2CallbackFunctions {
            logger,
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: &*log as *const Log as *mut c_void,
        });
        let names: [&CStr; 3] = [c"seq", c"Zahnrad-⚙-%s%n", c"x"];
        let name = b.pick(&names);
        let logging_on = b.u8() as i32 % 3;
        // SAFETY: valid strings and callbacks that live as long as the slot.
        let c = unsafe {
            (self.fns.fmi2Instantiate)(
                name.as_ptr(),
                1,
                self.model.guid.as_ptr(),
                c"file:///tmp/".as_ptr(),
                &*cb,
                0,
                logging_on,
            )
        };
        if c.is_null() {
            self.fail("fmi2Instantiate returned NULL for valid arguments");
        }
        self.stats.instances += 1;
        self.slots[k] = Some(Slot {
            c,
            live: true,
            log,
            _cb: cb,
            errors_logged: true,
            states: [std::ptr::null_mut(); STATE_SLOTS],
        });
    }

    /// The phase, read from a serialised state (None if the instance is not live).
    fn phase(&self, k: usize) -> Option<u32> {
        Some(phase_in(&self.serialized(k)?))
    }

    /// A serialised FMU state of instance `k` (None if it is not live).
    fn serialized(&self, k: usize) -> Option<Vec<u8>> {
        let s = self.slots[k].as_ref().filter(|s| s.live)?;
        let f = self.fns;
        let mut st: fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: a live instance, valid out-pointers.
        unsafe {
            if (f.fmi2GetFMUstate)(s.c, &mut st) != fmi2Status::Ok {
                self.fail("fmi2GetFMUstate failed on a live instance");
            }
            let mut n = 0usize;
            if (f.fmi2SerializedFMUstateSize)(s.c, st, &mut n) != fmi2Status::Ok || n < 60 {
                self.fail("fmi2SerializedFMUstateSize failed");
            }
            let mut buf = vec![0u8; n];
            if (f.fmi2SerializeFMUstate)(s.c, st, buf.as_mut_ptr(), n) != fmi2Status::Ok {
                self.fail("fmi2SerializeFMUstate failed");
            }
            if (f.fmi2FreeFMUstate)(s.c, &mut st) != fmi2Status::Ok || !st.is_null() {
                self.fail("fmi2FreeFMUstate failed");
            }
            Some(buf)
        }
    }

    fn value(&self, b: &mut Bytes, start: f64) -> f64 {
        match b.u8() % 16 {
            0..=5 => start,
            6 => start * 1.5,
            7 => start * 0.5,
            8 => -start,
            9 => 0.0,
            10 => f64::NAN,
            11 => b.pick(&[f64::INFINITY, f64::NEG_INFINITY]),
            12 => start * 1e6,
            13 => start * 1e-6,
            14 => b.pick(&[1e300, -1e300, 5e-324, f64::MAX]),
            _ => b.f64_raw(),
        }
    }

    /// Runs the sequence encoded by `data`; panics if an invariant is violated.
    pub fn run(&mut self, data: &[u8]) {
        let mut b = Bytes::new(data);
        self.stats.sequences += 1;
        self.instantiate(0, &mut b);
        let mut n = 0;
        while !b.is_empty() && n < 64 {
            n += 1;
            self.op(&mut b);
        }
    }

    fn op(&mut self, b: &mut Bytes) {
        let k = (b.u8() as usize) % SLOTS;
        let code = b.u8() % 44;
        if self.slots[k].is_none() {
            self.instantiate(k, b);
        }
        let f = *self.fns;
        let m = self.model.clone();
        let (c, live) = {
            let s = self.slots[k].as_ref().unwrap();
            (s.c, s.live)
        };
        // The phase before the call, and the FMU's time for the step calls (0 where the
        // instance is not live), from one serialised state.
        let (before, now) = match live.then(|| self.serialized(k)).flatten() {
            Some(buf) => (Some(phase_in(&buf)), time_in(&buf)),
            None => (None, 0.0),
        };
        if let Some(s) = self.slots[k].as_ref() {
            s.log.msgs.lock().unwrap().clear();
        }
        let vr_any = |b: &mut Bytes| -> u32 {
            match b.u8() % 8 {
                7 => b.u32(),
                _ => (b.u8() as u32) % (m.n_vr + 2),
            }
        };
        // SAFETY (all calls): `c` is a handle (live or deliberately dead); every array is
        // valid for the count passed.
        let (name, status): (&str, Option<fmi2Status>) = unsafe {
            match code {
                39..=41 => {
                    // The usual start of a master: setup, enter, exit in one go (so that
                    // random sequences spend most of their calls on a running instance).
                    let mut st = (f.fmi2SetupExperiment)(c, 0, 0.0, 0.0, 0, 0.0);
                    if st == fmi2Status::Ok {
                        st = (f.fmi2EnterInitializationMode)(c);
                    }
                    if st == fmi2Status::Ok {
                        st = (f.fmi2ExitInitializationMode)(c);
                    }
                    self.trace.push(format!("[{k}] Setup+Enter+Exit -> {st:?}"));
                    return;
                }
                0 if b.u8() % 2 == 0 => {
                    // Free, then maybe use the dead handle (use after free / double free).
                    (f.fmi2FreeInstance)(c);
                    if let Some(s) = self.slots[k].as_mut() {
                        s.live = false;
                    }
                    self.trace.push(format!("[{k}] FreeInstance"));
                    return;
                }
                1 if !live || b.u8() % 2 == 0 => {
                    if !live {
                        self.slots[k] = None;
                        self.instantiate(k, b);
                        self.trace.push(format!("[{k}] Instantiate"));
                        return;
                    }
                    ("Reset", Some((f.fmi2Reset)(c)))
                }
                1 => ("GetReal", {
                    let vrs = reals(&m);
                    let mut out = vec![0.0; vrs.len()];
                    let s = (f.fmi2GetReal)(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr());
                    if s == fmi2Status::Ok && out.iter().any(|x| !x.is_finite()) {
                        self.fail(&format!("fmi2GetReal OK with non-finite values {out:?}"));
                    }
                    Some(s)
                }),
                2 | 3 => {
                    let start = b.pick(&[0.0, 0.0, 1.5, -2.0, f64::NAN, 1e300]);
                    let stop = b.pick(&[
                        None,
                        None,
                        Some(start + 1e-3),
                        Some(start + 0.01),
                        Some(start - 1.0),
                    ]);
                    (
                        "SetupExperiment",
                        Some((f.fmi2SetupExperiment)(
                            c,
                            b.u8() as i32 % 2,
                            1e-6,
                            start,
                            stop.is_some() as i32,
                            stop.unwrap_or(0.0),
                        )),
                    )
                }
                4 | 5 => (
                    "EnterInitializationMode",
                    Some((f.fmi2EnterInitializationMode)(c)),
                ),
                6 | 7 => (
                    "ExitInitializationMode",
                    Some((f.fmi2ExitInitializationMode)(c)),
                ),
                8 if b.u8() % 2 == 0 => ("Terminate", Some((f.fmi2Terminate)(c))),
                0 | 8 => ("DoStep", {
                    let s = (f.fmi2DoStep)(c, now, 1e-4, 0);
                    if s == fmi2Status::Ok {
                        self.stats.steps_ok += 1;
                    }
                    Some(s)
                }),
                9..=16 => {
                    // fmi2DoStep: mostly from the current time with a sensible h.
                    let t = match b.u8() % 8 {
                        0..=5 => now,
                        6 => now + 1e-3,
                        _ => b.pick(&[0.0, -1.0, f64::NAN]),
                    };
                    let h = match b.u8() % 16 {
                        0..=6 => 1e-4,
                        7 => 1e-5,
                        8 => 1e-3,
                        9 => 3.7e-4,
                        10 => b.pick(&[0.0, -1e-4, f64::NAN, f64::INFINITY]),
                        11 => 1e3,
                        12 => 5e-324,
                        _ => (b.u8() as f64 + 1.0) * 4e-6,
                    };
                    let s = (f.fmi2DoStep)(c, t, h, b.u8() as i32 % 2);
                    self.trace.push(format!("[{k}] DoStep({t}, {h}) -> {s:?}"));
                    if s == fmi2Status::Ok {
                        self.stats.steps_ok += 1;
                        let vrs = reals(&m);
                        let mut out = vec![0.0; vrs.len()];
                        if (f.fmi2GetReal)(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
                            != fmi2Status::Ok
                        {
                            self.fail("fmi2GetReal fails after an fmi2OK step");
                        }
                        if let Some(i) = out.iter().position(|x| !x.is_finite()) {
                            self.fail(&format!("vr {} = {} after an fmi2OK step", vrs[i], out[i]));
                        }
                    }
                    ("DoStep", Some(s))
                }
                17..=20 => {
                    // fmi2SetReal of one or two variables (inputs most often).
                    let n = 1 + b.u8() as usize % 2;
                    let mut vrs = vec![];
                    let mut xs = vec![];
                    for _ in 0..n {
                        let i = match b.u8() % 4 {
                            0 | 1 => b.u8() as usize % 3, // an input
                            _ => b.u8() as usize % m.reals.len(),
                        };
                        let (vr, start) = m.reals[i];
                        vrs.push(if b.u8() % 16 == 0 { vr_any(b) } else { vr });
                        xs.push(self.value(b, start));
                    }
                    let s = (f.fmi2SetReal)(c, vrs.as_ptr(), n, xs.as_ptr());
                    self.trace
                        .push(format!("[{k}] SetReal({vrs:?}, {xs:?}) -> {s:?}"));
                    ("SetReal", Some(s))
                }
                21 | 22 => {
                    let (vr, start) = m.integers[b.u8() as usize % m.integers.len()];
                    let x = match b.u8() % 8 {
                        0..=3 => start,
                        4 => b.u8() as i32 % 4,
                        5 => -1,
                        6 => b.pick(&[i32::MAX, i32::MIN, 10_000, 4, 0]),
                        _ => b.u32() as i32,
                    };
                    let vr = if b.u8() % 8 == 0 { vr_any(b) } else { vr };
                    let s = (f.fmi2SetInteger)(c, [vr].as_ptr(), 1, [x].as_ptr());
                    self.trace
                        .push(format!("[{k}] SetInteger({vr}, {x}) -> {s:?}"));
                    ("SetInteger", Some(s))
                }
                23 => {
                    let vr = if b.u8() % 4 == 0 {
                        vr_any(b)
                    } else {
                        m.booleans[0]
                    };
                    let x = b.pick(&[0, 1, 2, -1]);
                    (
                        "SetBoolean",
                        Some((f.fmi2SetBoolean)(c, [vr].as_ptr(), 1, [x].as_ptr())),
                    )
                }
                24 | 25 => {
                    let vrs: Vec<u32> = if b.u8() % 2 == 0 {
                        reals(&m)
                    } else {
                        (0..1 + b.u8() % 4).map(|_| vr_any(b)).collect()
                    };
                    let mut out = vec![0.0; vrs.len()];
                    let s = (f.fmi2GetReal)(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr());
                    if s == fmi2Status::Ok && out.iter().any(|x| !x.is_finite()) {
                        self.fail(&format!("fmi2GetReal OK with non-finite values {out:?}"));
                    }
                    ("GetReal", Some(s))
                }
                26 => {
                    let vrs: Vec<u32> = (0..1 + b.u8() % 3).map(|_| vr_any(b)).collect();
                    let mut out = vec![0; vrs.len()];
                    let which = b.u8() % 3;
                    let (nm, s) = match which {
                        0 => (
                            "GetInteger",
                            (f.fmi2GetInteger)(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()),
                        ),
                        1 => (
                            "GetBoolean",
                            (f.fmi2GetBoolean)(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()),
                        ),
                        _ => {
                            let mut so: Vec<fmi2String> = vec![std::ptr::null(); vrs.len()];
                            (
                                "GetString",
                                (f.fmi2GetString)(c, vrs.as_ptr(), vrs.len(), so.as_mut_ptr()),
                            )
                        }
                    };
                    (nm, Some(s))
                }
                27 | 28 => {
                    // fmi2GetFMUstate into a slot (new, or overwriting a previous state).
                    let j = b.u8() as usize % STATE_SLOTS;
                    let slot = self.slots[k].as_mut().unwrap();
                    let s = (f.fmi2GetFMUstate)(c, &mut slot.states[j]);
                    ("GetFMUstate", Some(s))
                }
                29 | 30 => {
                    let j = b.u8() as usize % STATE_SLOTS;
                    let st = self.slots[k].as_ref().unwrap().states[j];
                    // A NULL slot is a legal-state call with a bad argument.
                    ("SetFMUstate", Some((f.fmi2SetFMUstate)(c, st)))
                }
                31 => {
                    // Free a state; a copy of the handle stays around, so a later free or
                    // set of the same slot is a double free / use after free.
                    let j = b.u8() as usize % STATE_SLOTS;
                    let slot = self.slots[k].as_mut().unwrap();
                    let mut copy = slot.states[j];
                    let s = (f.fmi2FreeFMUstate)(c, &mut copy);
                    if b.u8() % 2 == 0 {
                        slot.states[j] = copy; // the master forgets nothing
                    }
                    ("FreeFMUstate", Some(s))
                }
                32 | 33 => {
                    // Serialise a state into the buffer pool.
                    let j = b.u8() as usize % STATE_SLOTS;
                    let st = self.slots[k].as_ref().unwrap().states[j];
                    let mut n = 0usize;
                    let s = (f.fmi2SerializedFMUstateSize)(c, st, &mut n);
                    if s == fmi2Status::Ok {
                        if n > 1 << 24 {
                            self.fail(&format!("serialised size {n}"));
                        }
                        let mut buf = vec![0u8; n];
                        let s2 = (f.fmi2SerializeFMUstate)(c, st, buf.as_mut_ptr(), n);
                        if s2 != fmi2Status::Ok {
                            self.fail("fmi2SerializeFMUstate fails after the size was given");
                        }
                        if self.buffers.len() >= 4 {
                            self.buffers.remove(0);
                        }
                        self.buffers.push(buf);
                    }
                    ("SerializedFMUstateSize", Some(s))
                }
                34 | 35 => {
                    // Deserialise a pooled buffer, maybe damaged.
                    let mut buf = if self.buffers.is_empty() {
                        vec![0u8; 64]
                    } else {
                        let i = b.u8() as usize % self.buffers.len();
                        self.buffers[i].clone()
                    };
                    match b.u8() % 6 {
                        0 => {
                            let at = b.u32() as usize % buf.len();
                            buf[at] ^= b.u8() | 1;
                        }
                        1 => {
                            let n = b.u32() as usize % buf.len();
                            buf.truncate(n);
                        }
                        _ => {}
                    }
                    let j = b.u8() as usize % STATE_SLOTS;
                    let slot = self.slots[k].as_mut().unwrap();
                    let ptr = if buf.is_empty() {
                        std::ptr::null()
                    } else {
                        buf.as_ptr()
                    };
                    let s = (f.fmi2DeSerializeFMUstate)(c, ptr, buf.len(), &mut slot.states[j]);
                    ("DeSerializeFMUstate", Some(s))
                }
                36 => {
                    let on = b.u8() as i32 % 2;
                    let cats: Vec<&CStr> = match b.u8() % 5 {
                        0 => vec![],
                        1 => vec![c"logEvents"],
                        2 => vec![c"logCalls", c"logStatusWarning"],
                        3 => vec![c"logStatusError"],
                        _ => vec![c"logEvents", c"bogus%s"],
                    };
                    let ptrs: Vec<*const c_char> = cats.iter().map(|c| c.as_ptr()).collect();
                    let s = (f.fmi2SetDebugLogging)(c, on, ptrs.len(), ptrs.as_ptr());
                    if s == fmi2Status::Ok
                        && (cats.is_empty()
                            || cats.iter().any(|c| c.to_bytes() == b"logStatusError"))
                        && let Some(sl) = self.slots[k].as_mut()
                    {
                        sl.errors_logged = on != 0;
                    }
                    ("SetDebugLogging", Some(s))
                }
                37 => {
                    let vr = [gearpair_fmu::variables::by_name("mesh_force").map_or(0, |v| v.vr)];
                    let mut v = [0.0];
                    match b.u8() % 4 {
                        0 => (
                            "GetDirectionalDerivative",
                            Some((f.fmi2GetDirectionalDerivative)(
                                c,
                                vr.as_ptr(),
                                1,
                                vr.as_ptr(),
                                1,
                                [1.0].as_ptr(),
                                v.as_mut_ptr(),
                            )),
                        ),
                        1 => (
                            "SetRealInputDerivatives",
                            Some((f.fmi2SetRealInputDerivatives)(
                                c,
                                vr.as_ptr(),
                                1,
                                [1].as_ptr(),
                                v.as_ptr(),
                            )),
                        ),
                        2 => (
                            "GetRealOutputDerivatives",
                            Some((f.fmi2GetRealOutputDerivatives)(
                                c,
                                vr.as_ptr(),
                                1,
                                [1].as_ptr(),
                                v.as_mut_ptr(),
                            )),
                        ),
                        _ => ("CancelStep", Some((f.fmi2CancelStep)(c))),
                    }
                }
                38 => {
                    let kind = b.pick(&[0, 1, 2, 3, -1, 77]);
                    match b.u8() % 5 {
                        0 => {
                            let mut v = fmi2Status::Ok;
                            ("GetStatus", Some((f.fmi2GetStatus)(c, kind, &mut v)))
                        }
                        1 => {
                            let mut v = 0.0;
                            let s = (f.fmi2GetRealStatus)(c, kind, &mut v);
                            if s == fmi2Status::Ok && !v.is_finite() {
                                self.fail("fmi2LastSuccessfulTime not finite");
                            }
                            ("GetRealStatus", Some(s))
                        }
                        2 => {
                            let mut v = 0;
                            (
                                "GetIntegerStatus",
                                Some((f.fmi2GetIntegerStatus)(c, kind, &mut v)),
                            )
                        }
                        3 => {
                            let mut v = 0;
                            (
                                "GetBooleanStatus",
                                Some((f.fmi2GetBooleanStatus)(c, kind, &mut v)),
                            )
                        }
                        _ => {
                            let mut v: fmi2String = std::ptr::null();
                            (
                                "GetStringStatus",
                                Some((f.fmi2GetStringStatus)(c, kind, &mut v)),
                            )
                        }
                    }
                }
                _ => {
                    // A call on NULL: must be refused without a crash.
                    let s = (f.fmi2DoStep)(std::ptr::null_mut(), 0.0, 1e-4, 0);
                    if s != fmi2Status::Error {
                        self.fail("fmi2DoStep(NULL) did not return fmi2Error");
                    }
                    (f.fmi2FreeInstance)(std::ptr::null_mut());
                    return;
                }
            }
        };
        let Some(status) = status else { return };
        self.stats.calls += 1;
        if !name.starts_with("DoStep") {
            self.trace.push(format!("[{k}] {name} -> {status:?}"));
        }
        let slot = self.slots[k].as_ref().unwrap();
        let msgs: Vec<(fmi2Status, bool, String)> = slot.log.msgs.lock().unwrap().clone();
        if msgs.iter().any(|m| m.2.contains("internal error")) {
            self.stats.internal_errors += 1;
        }
        if let Some(m) = msgs.iter().find(|m| !m.1) {
            self.fail(&format!("message not printf-safe: {}", m.2));
        }
        match status {
            fmi2Status::Ok => self.stats.ok += 1,
            fmi2Status::Error => self.stats.errors += 1,
            other => self.fail(&format!("fmi2{name} returned {other:?}")),
        }
        if !live {
            if status != fmi2Status::Error {
                self.fail(&format!(
                    "fmi2{name} on a freed instance returned {status:?}"
                ));
            }
            if !msgs.is_empty() {
                self.fail("a freed instance logged through its callbacks");
            }
            return;
        }
        if status == fmi2Status::Error
            && slot.errors_logged
            && !msgs.iter().any(|m| m.0 == fmi2Status::Error)
        {
            self.fail(&format!(
                "fmi2{name} returned fmi2Error without logging a reason"
            ));
        }
        let after = self.phase(k);
        if let Some(ph) = before
            && !legal(name, ph)
        {
            self.stats.illegal += 1;
            if status != fmi2Status::Error {
                self.fail(&format!(
                    "fmi2{name} in phase {ph} is illegal but returned {status:?}"
                ));
            }
            if slot.errors_logged && !msgs.iter().any(|m| m.2.contains("Illegal call sequence")) {
                self.fail(&format!(
                    "fmi2{name} in phase {ph}: no 'Illegal call sequence'"
                ));
            }
            if after != Some(ph) {
                self.fail(&format!(
                    "illegal fmi2{name} changed the phase {ph} -> {after:?}"
                ));
            }
        }
    }
}
