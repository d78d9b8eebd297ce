//! The exported FMI 2.0 functions (common + Co-Simulation).
//!
//! Each function checks its pointers, runs its body inside `catch_unwind` (a panic becomes
//! fmi2Error and the Error state, never an unwind into C), checks the state machine mask
//! ("Illegal call sequence" → fmi2Error) and logs the reason of every error through the
//! master's logger.
//!
//! # Safety
//! `fmi2Component` and `fmi2FMUstate` values are handles, not pointers (see `registry`):
//! any value can be passed — NULL, freed, from another instance, garbage — and is looked
//! up, never dereferenced; an unknown one gives fmi2Error (and for fmi2FreeInstance,
//! nothing). What cannot be checked are the other pointers the standard prescribes:
//! arrays of at least `nvr` elements, NUL-terminated strings, writable out-pointers. NULL
//! is detected and rejected there; a dangling or too short array is the master's bug.
//!
//! `fmuType` and the `fmi2StatusKind` arguments are taken as `c_int`, not as the fmi-rs
//! enums: an out-of-range value from C would be undefined behaviour in a Rust enum, and
//! here it is a clean error. The ABI is the same (C enums are `int`).
#![allow(non_snake_case, clippy::missing_safety_doc)]

use super::instance::{
    Callbacks, Failure, Instance, LoggerFn, Phase, Res, Sink, log_to_c, logger_depth, mask,
};
use super::registry::{ForkGuard, Table};
use super::{uri, xml};
use fmi_rs::fmi2::types::*;
use std::cell::UnsafeCell;
use std::ffi::{CStr, CString, c_int};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::ptr;
use std::sync::{Mutex, TryLockError};

/// A live instance as the registry holds it: the instance behind its mutex, and a copy of
/// what is needed to report a call that cannot get the mutex (a concurrent or re-entrant
/// call, which FMI 2.0 does not allow).
pub(crate) struct Entry {
    name: CString,
    logger: Option<(LoggerFn, fmi2ComponentEnvironment)>,
    inst: Mutex<Instance>,
}

// SAFETY: `logger` holds the master's componentEnvironment, which the FMU never
// dereferences (see the `Send` note on `Sink`); the instance is behind a mutex.
unsafe impl Send for Entry {}
// SAFETY: as above; shared access only reads `name` and `logger` and locks `inst`.
unsafe impl Sync for Entry {}

/// Every live instance of this FMU in the process, by handle (see `registry`).
static INSTANCES: Table<Entry> = Table::new();

/// Number of live instances (tests: every free releases its instance).
pub fn live_instances() -> usize {
    INSTANCES.len()
}

/// Refuses a count no array can have (`n` elements of `T` beyond `isize::MAX` bytes):
/// building such a slice would be undefined behaviour even before a read.
fn check_len<T>(n: usize, what: &str, func: &str) -> Result<(), Failure> {
    let max = isize::MAX as usize / std::mem::size_of::<T>().max(1);
    if n > max {
        Err(Failure::rejected(format!(
            "{func}: {n} elements of {what} is larger than any array"
        )))
    } else {
        Ok(())
    }
}

/// # Safety
/// `p` points to `n` readable elements unless `n == 0`.
unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str, func: &str) -> Result<&'a [T], Failure> {
    if n == 0 {
        Ok(&[])
    } else if p.is_null() {
        Err(Failure::rejected(format!("{func}: {what} is NULL")))
    } else {
        check_len::<T>(n, what, func)?;
        // SAFETY: the caller passes an array of n elements (FMI calling convention).
        Ok(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

/// # Safety
/// `p` points to `n` writable elements unless `n == 0`.
unsafe fn slice_mut<'a, T>(
    p: *mut T,
    n: usize,
    what: &str,
    func: &str,
) -> Result<&'a mut [T], Failure> {
    if n == 0 {
        Ok(&mut [])
    } else if p.is_null() {
        Err(Failure::rejected(format!("{func}: {what} is NULL")))
    } else {
        check_len::<T>(n, what, func)?;
        // SAFETY: as above.
        Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

/// Both arrays of a get/set call are checked for NULL before either is read, so that a
/// NULL value array is reported as such whatever the count.
fn check_arrays<T, U>(vr: *const T, value: *const U, n: usize, func: &str) -> Result<(), Failure> {
    if n > 0 && vr.is_null() {
        return Err(Failure::rejected(format!("{func}: vr[] is NULL")));
    }
    if n > 0 && value.is_null() {
        return Err(Failure::rejected(format!("{func}: value[] is NULL")));
    }
    Ok(())
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "panic".to_owned()
    }
}

/// Runs `body` on the instance behind `c` with the state-machine check, panic guard and
/// error logging. `c` is a handle: anything that is not a live instance of this FMU
/// (NULL, freed, foreign, garbage) is rejected without being dereferenced.
fn with_instance(
    c: fmi2Component,
    func: &'static str,
    allowed: u16,
    body: impl FnOnce(&mut Instance) -> Res,
) -> fmi2Status {
    let Some(entry) = INSTANCES.get(c as usize) else {
        return fmi2Status::Error;
    };
    let mut guard = match entry.inst.try_lock() {
        Ok(g) => g,
        // A panic inside a call is caught below while the lock is held, so poisoning
        // cannot happen; should it, the instance is still consistent enough to report.
        Err(TryLockError::Poisoned(p)) => p.into_inner(),
        Err(TryLockError::WouldBlock) => {
            // A call from inside a logger callback (the outer call holds the lock and is
            // logging) is reported through that same logger once: a logger that calls back
            // on every message would otherwise be re-entered by the report of its own
            // refused call, and again by the next report, until the stack overflows.
            // Nested deeper, the refusal is only the fmi2Error the logger gets back.
            if let Some((logger, env)) = entry.logger
                && logger_depth() <= 1
            {
                // SAFETY: the master's logger from fmi2Instantiate.
                unsafe {
                    log_to_c(
                        logger,
                        env,
                        &entry.name,
                        fmi2Status::Error,
                        "logStatusError",
                        &format!(
                            "{func}: called while another call on this instance is running (from another thread, or from inside the logger); FMI 2.0 allows one call at a time per instance"
                        ),
                    )
                };
            }
            return fmi2Status::Error;
        }
    };
    let inst: &mut Instance = &mut guard;
    let result = catch_unwind(AssertUnwindSafe(|| {
        let res = if inst.phase.allowed(allowed) {
            body(inst)
        } else {
            Err(Failure::rejected(format!(
                "{func}: Illegal call sequence (the instance is in state {:?})",
                inst.phase
            )))
        };
        let status = match res {
            Ok(s) => s,
            Err(f) => {
                if f.enter_error_state {
                    inst.phase = Phase::Error;
                }
                inst.log_error(&f.msg);
                fmi2Status::Error
            }
        };
        if inst.log.calls {
            inst.log(fmi2Status::Ok, "logCalls", &format!("{func} -> {status:?}"));
        }
        status
    }));
    match result {
        Ok(s) => s,
        Err(payload) => {
            let msg = panic_message(payload.as_ref());
            let _ = catch_unwind(AssertUnwindSafe(|| {
                inst.phase = Phase::Error;
                inst.log_error(&format!(
                    "{func}: internal error ({msg}); the instance is in the Error state: call fmi2Reset or fmi2FreeInstance"
                ));
            }));
            fmi2Status::Error
        }
    }
}

// ---------------------------------------------------------------------------------------
// Inquire version numbers and platform
// ---------------------------------------------------------------------------------------

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetTypesPlatform() -> fmi2String {
    c"default".as_ptr()
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetVersion() -> fmi2String {
    c"2.0".as_ptr()
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    const F: &str = "fmi2SetDebugLogging";
    with_instance(c, F, mask::SET_DEBUG_LOGGING, |i| {
        // SAFETY: FMI calling convention.
        let cats = unsafe { slice(categories, nCategories, "categories[]", F) }?;
        let mut names = Vec::with_capacity(cats.len());
        for &p in cats {
            if p.is_null() {
                return Err(Failure::rejected(format!("{F}: a category is NULL")));
            }
            // SAFETY: non-null NUL-terminated string.
            names.push(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned());
        }
        i.set_debug_logging(loggingOn != fmi2False, &names)
    })
}

// ---------------------------------------------------------------------------------------
// Creation and destruction
// ---------------------------------------------------------------------------------------

/// # Safety
/// `p` is NULL or a NUL-terminated string.
unsafe fn opt_str(p: fmi2String) -> Option<String> {
    // SAFETY: as documented.
    (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Instantiate(
    instanceName: fmi2String,
    fmuType: c_int,
    fmuGUID: fmi2String,
    fmuResourceLocation: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    let r = catch_unwind(AssertUnwindSafe(|| {
        if functions.is_null() {
            return ptr::null_mut();
        }
        // SAFETY: `fmi2CallbackFunctions` and `Callbacks` have the same layout (checked at
        // compile time); `Callbacks` accepts a NULL logger.
        let cb = unsafe { &*(functions as *const Callbacks) };
        let Some(logger) = cb.logger else {
            return ptr::null_mut();
        };
        let env = cb.component_environment;
        // The name is kept byte for byte (it need not be UTF-8): the logger gets back
        // exactly what the master passed.
        let cname = if instanceName.is_null() {
            CString::default()
        } else {
            // SAFETY: a NUL-terminated FMI string.
            unsafe { CStr::from_ptr(instanceName) }.to_owned()
        };
        let fail = |msg: &str| {
            // SAFETY: the master's logger.
            unsafe {
                log_to_c(
                    logger,
                    env,
                    &cname,
                    fmi2Status::Error,
                    "logStatusError",
                    msg,
                )
            };
            ptr::null_mut()
        };
        if cname.as_bytes().is_empty() {
            return fail("fmi2Instantiate: instanceName must be a non-empty string");
        }
        if fmuType != fmi2Type::CoSimulation as c_int {
            return fail(&format!(
                "fmi2Instantiate: fmuType = {fmuType}: {} supports Co-Simulation (fmi2CoSimulation = 1) only",
                xml::MODEL_IDENTIFIER
            ));
        }
        let expected = xml::guid_cached();
        // SAFETY: FMI string.
        match unsafe { opt_str(fmuGUID) } {
            Some(g) if g == expected => {}
            other => {
                return fail(&format!(
                    "fmi2Instantiate: GUID {} does not match this binary's {expected}: the modelDescription.xml is from another build",
                    other.map_or("NULL".to_owned(), |g| format!("`{g}`"))
                ));
            }
        }
        // Read as bytes: a lossy conversion would silently name another directory.
        let location = (!fmuResourceLocation.is_null())
            // SAFETY: a NUL-terminated FMI string.
            .then(|| unsafe { CStr::from_ptr(fmuResourceLocation) }.to_bytes());
        let resource_dir = match location {
            None => None,
            Some(loc) => match uri::resource_path_bytes(loc) {
                Ok(p) => Some(p),
                Err(e) => {
                    // The FMU ships no resources, so this is not fatal.
                    // SAFETY: the master's logger.
                    unsafe {
                        log_to_c(
                            logger,
                            env,
                            &cname,
                            fmi2Status::Warning,
                            "logStatusWarning",
                            &format!("fmi2Instantiate: {e}; continuing without resources"),
                        )
                    };
                    None
                }
            },
        };
        let inst = Instance::new(
            cname.clone(),
            Sink::C { logger, env },
            loggingOn != fmi2False,
            resource_dir,
        );
        install_fork_handlers();
        register(inst, Some((logger, env))) as fmi2Component
    }));
    r.unwrap_or(ptr::null_mut())
}

/// The registry's write lock while the process forks, between the `pthread_atfork`
/// prepare handler and the parent or child handler.
struct ForkSlot(UnsafeCell<Option<ForkGuard<Entry>>>);

// SAFETY: only the fork handlers touch the slot, and glibc runs them under its own
// fork lock: one fork's prepare … parent/child sequence at a time, all in the forking
// thread (in the child, its copy).
unsafe impl Sync for ForkSlot {}

static FORK_SLOT: ForkSlot = ForkSlot(UnsafeCell::new(None));

extern "C" fn before_fork() {
    let guard = INSTANCES.lock_for_fork();
    // SAFETY: see `ForkSlot`.
    unsafe { *FORK_SLOT.0.get() = Some(guard) };
}

extern "C" fn after_fork() {
    // SAFETY: see `ForkSlot`; dropping the guard releases the lock.
    drop(unsafe { (*FORK_SLOT.0.get()).take() });
}

#[cfg(unix)]
unsafe extern "C" {
    fn pthread_atfork(
        prepare: Option<extern "C" fn()>,
        parent: Option<extern "C" fn()>,
        child: Option<extern "C" fn()>,
    ) -> c_int;
}

/// Makes fork() safe for a child that uses the FMU: a child forked while another thread
/// was inside the registry (looking up its instance for a call) would find the lock held
/// by a thread that does not exist in it and block in its first fmi2Instantiate forever
/// (4 of 100 forks under a stepping thread). The prepare handler takes the registry's
/// lock, so that the table is consistent and unlocked in both processes after the fork.
///
/// Why atfork handlers rather than a lock-free registry: the lock is held only for a
/// hash-map operation, so waiting for it in the prepare handler costs nothing, and the
/// table stays a plain map. An instance that another thread of the parent was calling at
/// the time of the fork stays locked in the child; calls on it there are refused with
/// fmi2Error ("called while another call … is running"), never blocked.
///
/// glibc's `pthread_atfork` (from libc_nonshared) registers the handlers for this shared
/// object, and `dlclose` unregisters them with it.
fn install_fork_handlers() {
    static INSTALLED: std::sync::Once = std::sync::Once::new();
    INSTALLED.call_once(|| {
        // Initialised here rather than on first use in a child: a fork while another
        // thread initialises them would leave the child waiting for the initialisation.
        let _ = xml::guid_cached();
        let _ = super::instance::interface_fingerprint();
        #[cfg(unix)]
        // SAFETY: the handlers are plain functions of this library; registering cannot
        // fail except for lack of memory, in which case fork simply stays as it was.
        unsafe {
            pthread_atfork(Some(before_fork), Some(after_fork), Some(after_fork));
        }
    });
}

/// Registers an instance; returns its handle.
fn register(inst: Instance, logger: Option<(LoggerFn, fmi2ComponentEnvironment)>) -> usize {
    INSTANCES.insert(Entry {
        name: inst.name.clone(),
        logger,
        inst: Mutex::new(inst),
    })
}

/// Frees the instance and every FMU state it still owns. A handle that is not a live
/// instance (NULL, freed already, foreign) is ignored: the function returns nothing, and
/// FMI 2.0 leaves a double free to the FMU.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        let Some(entry) = INSTANCES.remove(c as usize) else {
            return;
        };
        // Not locked if another call is running on it (a master error): the instance is
        // then dropped when that call returns and releases the last reference.
        if let Ok(inst) = entry.inst.try_lock()
            && inst.log.calls
        {
            let mut inst = inst;
            inst.log(fmi2Status::Ok, "logCalls", "fmi2FreeInstance");
        }
        drop(entry);
    }));
}

// ---------------------------------------------------------------------------------------
// Initialisation, termination, reset
// ---------------------------------------------------------------------------------------

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    toleranceDefined: fmi2Boolean,
    tolerance: fmi2Real,
    startTime: fmi2Real,
    stopTimeDefined: fmi2Boolean,
    stopTime: fmi2Real,
) -> fmi2Status {
    with_instance(c, "fmi2SetupExperiment", mask::SETUP_EXPERIMENT, |i| {
        i.setup_experiment(
            (toleranceDefined != fmi2False).then_some(tolerance),
            startTime,
            (stopTimeDefined != fmi2False).then_some(stopTime),
        )
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    with_instance(
        c,
        "fmi2EnterInitializationMode",
        mask::ENTER_INITIALIZATION_MODE,
        Instance::enter_initialization_mode,
    )
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    with_instance(
        c,
        "fmi2ExitInitializationMode",
        mask::EXIT_INITIALIZATION_MODE,
        Instance::exit_initialization_mode,
    )
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    with_instance(c, "fmi2Terminate", mask::TERMINATE, Instance::terminate)
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    with_instance(c, "fmi2Reset", mask::NOT_IN_PROGRESS, Instance::reset)
}

// ---------------------------------------------------------------------------------------
// Getting and setting values
// ---------------------------------------------------------------------------------------

macro_rules! getter {
    ($fname:ident, $t:ty, $method:ident) => {
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $fname(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *mut $t,
        ) -> fmi2Status {
            const F: &str = stringify!($fname);
            with_instance(c, F, mask::GET, |i| {
                check_arrays(vr, value, nvr, F)?;
                // SAFETY: FMI calling convention.
                let vrs = unsafe { slice(vr, nvr, "vr[]", F) }?;
                // SAFETY: FMI calling convention.
                let out = unsafe { slice_mut(value, nvr, "value[]", F) }?;
                i.$method(vrs, out)
            })
        }
    };
}

macro_rules! setter {
    ($fname:ident, $t:ty, $method:ident) => {
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $fname(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *const $t,
        ) -> fmi2Status {
            const F: &str = stringify!($fname);
            with_instance(c, F, mask::SET, |i| {
                check_arrays(vr, value, nvr, F)?;
                // SAFETY: FMI calling convention.
                let vrs = unsafe { slice(vr, nvr, "vr[]", F) }?;
                // SAFETY: FMI calling convention.
                let vals = unsafe { slice(value, nvr, "value[]", F) }?;
                i.$method(vrs, vals)
            })
        }
    };
}

getter!(fmi2GetReal, fmi2Real, get_real);
getter!(fmi2GetInteger, fmi2Integer, get_integer);
getter!(fmi2GetBoolean, fmi2Boolean, get_boolean);
setter!(fmi2SetReal, fmi2Real, set_real);
setter!(fmi2SetInteger, fmi2Integer, set_integer);
setter!(fmi2SetBoolean, fmi2Boolean, set_boolean);

fn no_strings<U>(nvr: usize, vr: *const fmi2ValueReference, value: *const U, func: &str) -> Res {
    check_arrays(vr, value, nvr, func)?;
    if nvr == 0 {
        return Ok(fmi2Status::Ok);
    }
    // SAFETY: FMI calling convention: vr has nvr >= 1 elements; only the first is read.
    let first = unsafe { *vr };
    Err(Failure::rejected(format!(
        "{func}: the FMU has no String variables (value reference {first})"
    )))
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    with_instance(c, "fmi2GetString", mask::GET, |_| {
        no_strings(nvr, vr, value, "fmi2GetString")
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    with_instance(c, "fmi2SetString", mask::SET, |_| {
        no_strings(nvr, vr, value, "fmi2SetString")
    })
}

// ---------------------------------------------------------------------------------------
// FMU state
// ---------------------------------------------------------------------------------------

// FMU states are handles owned by their instance (see `registry` and
// `Instance::states`): a state that is freed twice, used after free, used with another
// instance or made up is an unknown handle, reported as an error without a dereference.

/// The handle in a master's `fmi2FMUstate*` slot; `None` for NULL.
///
/// # Safety
/// `slot` is a non-NULL pointer to a writable `fmi2FMUstate`.
unsafe fn read_slot(slot: *mut fmi2FMUstate) -> Option<usize> {
    // SAFETY: the caller's contract.
    let h = unsafe { *slot };
    (!h.is_null()).then_some(h as usize)
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    const F: &str = "fmi2GetFMUstate";
    with_instance(c, F, mask::NOT_IN_PROGRESS, |i| {
        if FMUstate.is_null() {
            return Err(Failure::rejected(format!("{F}: FMUstate is NULL")));
        }
        // SAFETY: non-null out-pointer (FMI calling convention).
        let previous = unsafe { read_slot(FMUstate) };
        let h = i.get_fmu_state(previous, F)?;
        // SAFETY: as above.
        unsafe { *FMUstate = h as fmi2FMUstate };
        Ok(fmi2Status::Ok)
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    const F: &str = "fmi2SetFMUstate";
    with_instance(c, F, mask::NOT_IN_PROGRESS, |i| {
        if FMUstate.is_null() {
            return Err(Failure::rejected(format!("{F}: FMUstate is NULL")));
        }
        i.set_fmu_state(FMUstate as usize, F)
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    const F: &str = "fmi2FreeFMUstate";
    with_instance(c, F, mask::NOT_IN_PROGRESS, |i| {
        if FMUstate.is_null() {
            return Err(Failure::rejected(format!("{F}: FMUstate is NULL")));
        }
        // SAFETY: non-null pointer to the master's slot.
        let Some(h) = (unsafe { read_slot(FMUstate) }) else {
            // Freeing NULL does nothing, as free(NULL) does.
            return Ok(fmi2Status::Ok);
        };
        i.free_fmu_state(h, F)?;
        // SAFETY: as above.
        unsafe { *FMUstate = ptr::null_mut() };
        Ok(fmi2Status::Ok)
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    const F: &str = "fmi2SerializedFMUstateSize";
    with_instance(c, F, mask::NOT_IN_PROGRESS, |i| {
        if size.is_null() {
            return Err(Failure::rejected(format!("{F}: size is NULL")));
        }
        let n = i.serialized_state(FMUstate as usize, F)?.len();
        // SAFETY: non-null out-pointer.
        unsafe { *size = n };
        Ok(fmi2Status::Ok)
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    const F: &str = "fmi2SerializeFMUstate";
    with_instance(c, F, mask::NOT_IN_PROGRESS, |i| {
        let bytes = i.serialized_state(FMUstate as usize, F)?;
        if size < bytes.len() {
            return Err(Failure::rejected(format!(
                "{F}: buffer of {size} bytes is too small: fmi2SerializedFMUstateSize gives {}",
                bytes.len()
            )));
        }
        // SAFETY: FMI calling convention: a buffer of `size` bytes.
        let out = unsafe { slice_mut(serializedState, bytes.len(), "serializedState", F) }?;
        out.copy_from_slice(bytes);
        Ok(fmi2Status::Ok)
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    const F: &str = "fmi2DeSerializeFMUstate";
    with_instance(c, F, mask::NOT_IN_PROGRESS, |i| {
        if FMUstate.is_null() {
            return Err(Failure::rejected(format!("{F}: FMUstate is NULL")));
        }
        if size == 0 || serializedState.is_null() {
            return Err(Failure::rejected(format!(
                "{F}: empty or NULL serialised state"
            )));
        }
        // SAFETY: FMI calling convention.
        let bytes = unsafe { slice(serializedState, size, "serializedState", F) }?;
        // SAFETY: non-null out-pointer.
        let previous = unsafe { read_slot(FMUstate) };
        let h = i.deserialize_fmu_state(bytes, previous, F)?;
        // SAFETY: as above.
        unsafe { *FMUstate = h as fmi2FMUstate };
        Ok(fmi2Status::Ok)
    })
}

// ---------------------------------------------------------------------------------------
// Not supported: directional derivatives, input/output derivatives, asynchronous steps
// ---------------------------------------------------------------------------------------

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    _vUnknown_ref: *const fmi2ValueReference,
    _nUnknown: usize,
    _vKnown_ref: *const fmi2ValueReference,
    _nKnown: usize,
    _dvKnown: *const fmi2Real,
    _dvUnknown: *mut fmi2Real,
) -> fmi2Status {
    // The standard allows the call where fmi2GetReal is allowed (not in the instantiated
    // state): outside those states it is an illegal call sequence like any other.
    with_instance(c, "fmi2GetDirectionalDerivative", mask::GET, |_| {
        Err(Failure::rejected(
            "fmi2GetDirectionalDerivative: not supported (providesDirectionalDerivative=\"false\")",
        ))
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> fmi2Status {
    with_instance(
        c,
        "fmi2SetRealInputDerivatives",
        mask::SET_REAL_INPUT_DERIVATIVES,
        |_| {
            Err(Failure::rejected(
                "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs=\"false\"): inputs are held constant over a step",
            ))
        },
    )
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> fmi2Status {
    with_instance(
        c,
        "fmi2GetRealOutputDerivatives",
        mask::GET_REAL_OUTPUT_DERIVATIVES,
        |_| {
            Err(Failure::rejected(
                "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder=\"0\")",
            ))
        },
    )
}

// ---------------------------------------------------------------------------------------
// Stepping and status
// ---------------------------------------------------------------------------------------

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    with_instance(c, "fmi2DoStep", mask::DO_STEP, |i| {
        i.do_step(currentCommunicationPoint, communicationStepSize)
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    // fmi2DoStep never returns fmi2Pending, so the state StepInProgress never occurs and
    // the mask rejects every call.
    with_instance(c, "fmi2CancelStep", mask::CANCEL_STEP, |_| {
        Err(Failure::rejected(
            "fmi2CancelStep: asynchronous steps are not supported",
        ))
    })
}

const DO_STEP_STATUS: c_int = fmi2StatusKind::DoStepStatus as c_int;
const PENDING_STATUS: c_int = fmi2StatusKind::PendingStatus as c_int;
const LAST_SUCCESSFUL_TIME: c_int = fmi2StatusKind::LastSuccessfulTime as c_int;
const TERMINATED: c_int = fmi2StatusKind::Terminated as c_int;

/// The status kinds this FMU cannot answer: they concern asynchronous steps and
/// fmi2Discard, which it never returns.
fn status_not_available(func: &str, kind: c_int) -> Res {
    let name = match kind {
        DO_STEP_STATUS => "fmi2DoStepStatus",
        PENDING_STATUS => "fmi2PendingStatus",
        LAST_SUCCESSFUL_TIME => "fmi2LastSuccessfulTime",
        TERMINATED => "fmi2Terminated",
        _ => {
            return Err(Failure::rejected(format!(
                "{func}: {kind} is not an fmi2StatusKind"
            )));
        }
    };
    Err(Failure::rejected(format!(
        "{func}: {name} is not available from this function (fmi2DoStep never returns fmi2Pending or fmi2Discard)"
    )))
}

fn out_ptr<'a, T>(p: *mut T, func: &str) -> Result<&'a mut T, Failure> {
    if p.is_null() {
        Err(Failure::rejected(format!("{func}: value is NULL")))
    } else {
        // SAFETY: non-null out-pointer from the master.
        Ok(unsafe { &mut *p })
    }
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    s: c_int,
    _value: *mut fmi2Status,
) -> fmi2Status {
    with_instance(c, "fmi2GetStatus", mask::GET_STATUS, |_| {
        status_not_available("fmi2GetStatus", s)
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    s: c_int,
    value: *mut fmi2Real,
) -> fmi2Status {
    const F: &str = "fmi2GetRealStatus";
    with_instance(c, F, mask::GET_STATUS, |i| {
        if s == LAST_SUCCESSFUL_TIME {
            *out_ptr(value, F)? = i.time();
            Ok(fmi2Status::Ok)
        } else {
            status_not_available(F, s)
        }
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    s: c_int,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    with_instance(c, "fmi2GetIntegerStatus", mask::GET_STATUS, |_| {
        status_not_available("fmi2GetIntegerStatus", s)
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    s: c_int,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    const F: &str = "fmi2GetBooleanStatus";
    with_instance(c, F, mask::GET_STATUS, |_| {
        if s == TERMINATED {
            // The FMU never asks the master to stop.
            *out_ptr(value, F)? = fmi2False;
            Ok(fmi2Status::Ok)
        } else {
            status_not_available(F, s)
        }
    })
}

#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    s: c_int,
    _value: *mut fmi2String,
) -> fmi2Status {
    with_instance(c, "fmi2GetStringStatus", mask::GET_STATUS, |_| {
        status_not_available("fmi2GetStringStatus", s)
    })
}

// The signatures must match the standard's function types (as fmi-rs declares them); the
// compiler checks it here. fmi2Instantiate and the status functions take `c_int` for the C
// enums (see the module note), which is the same ABI.
const _: () = {
    let _: fmi2GetTypesPlatformTYPE = fmi2GetTypesPlatform;
    let _: fmi2GetVersionTYPE = fmi2GetVersion;
    let _: fmi2SetDebugLoggingTYPE = fmi2SetDebugLogging;
    let _: fmi2FreeInstanceTYPE = fmi2FreeInstance;
    let _: fmi2SetupExperimentTYPE = fmi2SetupExperiment;
    let _: fmi2EnterInitializationModeTYPE = fmi2EnterInitializationMode;
    let _: fmi2ExitInitializationModeTYPE = fmi2ExitInitializationMode;
    let _: fmi2TerminateTYPE = fmi2Terminate;
    let _: fmi2ResetTYPE = fmi2Reset;
    let _: fmi2GetRealTYPE = fmi2GetReal;
    let _: fmi2GetIntegerTYPE = fmi2GetInteger;
    let _: fmi2GetBooleanTYPE = fmi2GetBoolean;
    let _: fmi2GetStringTYPE = fmi2GetString;
    let _: fmi2SetRealTYPE = fmi2SetReal;
    let _: fmi2SetIntegerTYPE = fmi2SetInteger;
    let _: fmi2SetBooleanTYPE = fmi2SetBoolean;
    let _: fmi2SetStringTYPE = fmi2SetString;
    let _: fmi2GetFMUstateTYPE = fmi2GetFMUstate;
    let _: fmi2SetFMUstateTYPE = fmi2SetFMUstate;
    let _: fmi2FreeFMUstateTYPE = fmi2FreeFMUstate;
    let _: fmi2SerializedFMUstateSizeTYPE = fmi2SerializedFMUstateSize;
    let _: fmi2SerializeFMUstateTYPE = fmi2SerializeFMUstate;
    let _: fmi2DeSerializeFMUstateTYPE = fmi2DeSerializeFMUstate;
    let _: fmi2GetDirectionalDerivativeTYPE = fmi2GetDirectionalDerivative;
    let _: fmi2SetRealInputDerivativesTYPE = fmi2SetRealInputDerivatives;
    let _: fmi2GetRealOutputDerivativesTYPE = fmi2GetRealOutputDerivatives;
    let _: fmi2DoStepTYPE = fmi2DoStep;
    let _: fmi2CancelStepTYPE = fmi2CancelStep;
};

#[cfg(test)]
mod tests {
    use super::*;

    fn registered() -> fmi2Component {
        register(
            Instance::new(c"t".into(), Sink::Memory(vec![]), false, None),
            None,
        ) as fmi2Component
    }

    fn phase_and_messages(c: fmi2Component) -> (Phase, Vec<String>) {
        let e = INSTANCES.get(c as usize).unwrap();
        let i = e.inst.lock().unwrap();
        (i.phase, i.messages())
    }

    #[test]
    fn a_panic_becomes_an_error_and_the_error_state() {
        let c = registered();
        let s = with_instance(c, "fmi2Test", mask::ANY, |_| panic!("boom"));
        assert_eq!(s, fmi2Status::Error);
        let (phase, msgs) = phase_and_messages(c);
        assert_eq!(phase, Phase::Error);
        assert!(
            msgs.iter()
                .any(|m| m.contains("fmi2Test: internal error (boom)")),
            "{msgs:?}"
        );
        // In the Error state only reset/free/get/state functions are allowed.
        assert_eq!(
            with_instance(c, "fmi2DoStep", mask::DO_STEP, |_| Ok(fmi2Status::Ok)),
            fmi2Status::Error
        );
        assert_eq!(
            with_instance(c, "fmi2Reset", mask::NOT_IN_PROGRESS, Instance::reset),
            fmi2Status::Ok
        );
        // SAFETY: the instance made above.
        unsafe { fmi2FreeInstance(c) };
    }

    #[test]
    fn foreign_freed_and_reentrant_handles_are_rejected() {
        let mut junk = [0u64; 64];
        let c = junk.as_mut_ptr() as fmi2Component;
        assert_eq!(
            with_instance(c, "fmi2Test", mask::ANY, |_| Ok(fmi2Status::Ok)),
            fmi2Status::Error
        );
        assert!(
            junk.iter().all(|&w| w == 0),
            "foreign memory is not touched"
        );
        let c = registered();
        // SAFETY: handles only.
        unsafe {
            fmi2FreeInstance(c);
            // Use after free and double free: unknown handle.
            assert_eq!(fmi2EnterInitializationMode(c), fmi2Status::Error);
            fmi2FreeInstance(c);
        }
        // A call from inside another call on the same instance (e.g. from the logger)
        // gets fmi2Error instead of a second &mut to the instance.
        let c = registered();
        let inner = with_instance(c, "fmi2Outer", mask::ANY, |_| {
            let s = with_instance(c, "fmi2Inner", mask::ANY, |_| Ok(fmi2Status::Ok));
            assert_eq!(s, fmi2Status::Error);
            Ok(fmi2Status::Ok)
        });
        assert_eq!(inner, fmi2Status::Ok);
        // SAFETY: the instance made above.
        unsafe { fmi2FreeInstance(c) };
    }
}
