//! The FMI 2.0 functions (common, Co-Simulation and Model Exchange), generic over the
//! model: each is
//! `fmi2X::<M>`, and [`crate::fmi2_export!`] exports them from a model's cdylib under the
//! standard's names.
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
//! `fmuType` and the `fmi2StatusKind` arguments are taken as `c_int`, not as Rust
//! enums: an out-of-range value from C would be undefined behaviour in a Rust enum, and
//! here it is a clean error. The ABI is the same (C enums are `int`).
#![allow(non_snake_case, clippy::missing_safety_doc)]

use crate::instance::{Instance, Interface};
use crate::logging::{Callbacks, LoggerFn, Sink, log_to_c, logger_depth};
use crate::machine::{Failure, Phase, Res, mask};
use crate::registry::{ForkGuard, Table};
use crate::types::*;
use crate::uri;
use crate::{Model, ModelExchange};
use std::cell::UnsafeCell;
use std::ffi::{CStr, CString, c_int};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::ptr;
use std::sync::{Mutex, TryLockError};

/// A live instance as the registry holds it: the instance behind its mutex, and a copy of
/// what is needed to report a call that cannot get the mutex (a concurrent or re-entrant
/// call, which FMI 2.0 does not allow).
pub(crate) struct Entry<M> {
    name: CString,
    logger: Option<(LoggerFn, fmi2ComponentEnvironment)>,
    inst: Mutex<Instance<M>>,
}

// SAFETY: `logger` holds the master's componentEnvironment, which the FMU never
// dereferences (see the `Send` note on `Sink`); the instance is behind a mutex.
unsafe impl<M: Send> Send for Entry<M> {}
// SAFETY: as above; shared access only reads `name` and `logger` and locks `inst`.
unsafe impl<M: Send> Sync for Entry<M> {}

/// Every live instance of one model in the process, by handle (see `registry`), and the
/// bookkeeping of its fork handlers. One static per exported model, made by
/// [`crate::fmi2_export!`] (Rust has no generic statics).
pub struct Registry<M: 'static> {
    instances: Table<Entry<M>>,
    fork_slot: ForkSlot<M>,
    fork_handlers: std::sync::Once,
}

impl<M: 'static> Registry<M> {
    pub const fn new() -> Registry<M> {
        Registry {
            instances: Table::new(),
            fork_slot: ForkSlot(UnsafeCell::new(None)),
            fork_handlers: std::sync::Once::new(),
        }
    }
}

impl<M: 'static> Default for Registry<M> {
    fn default() -> Self {
        Self::new()
    }
}

/// One set of FMI functions for a model and the static registry behind them:
/// [`crate::fmi2_export!`] and [`crate::fmi2_functions!`] implement this for a local marker
/// type (a trait impl for a model type of another crate would break the orphan rule).
pub trait Exported: 'static {
    type Model: Model;
    fn registry() -> &'static Registry<Self::Model>;
}

/// Number of live instances (tests: every free releases its instance).
pub fn live_instances<E: Exported>() -> usize {
    E::registry().instances.len()
}

/// Refuses a count no array can have (`n` elements of `T` beyond `isize::MAX` bytes):
/// building such a slice would be undefined behaviour even before a read.
pub(crate) fn check_len<T>(n: usize, what: &str, func: &str) -> Result<(), Failure> {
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
pub(crate) unsafe fn slice<'a, T>(
    p: *const T,
    n: usize,
    what: &str,
    func: &str,
) -> Result<&'a [T], Failure> {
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
pub(crate) unsafe fn slice_mut<'a, T>(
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
pub(crate) fn check_arrays<T, U>(
    vr: *const T,
    value: *const U,
    n: usize,
    func: &str,
) -> Result<(), Failure> {
    if n > 0 && vr.is_null() {
        return Err(Failure::rejected(format!("{func}: vr[] is NULL")));
    }
    if n > 0 && value.is_null() {
        return Err(Failure::rejected(format!("{func}: value[] is NULL")));
    }
    Ok(())
}

pub(crate) fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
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
fn with_instance<E: Exported>(
    c: fmi2Component,
    func: &'static str,
    allowed: u16,
    body: impl FnOnce(&mut Instance<E::Model>) -> Res,
) -> fmi2Status {
    let Some(entry) = E::registry().instances.get(c as usize) else {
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
    let inst: &mut Instance<E::Model> = &mut guard;
    let result = catch_unwind(AssertUnwindSafe(|| {
        let res = if inst.phase().allowed(allowed) {
            body(inst)
        } else {
            Err(Failure::rejected(format!(
                "{func}: Illegal call sequence (the instance is in state {:?})",
                inst.phase()
            )))
        };
        let status = match res {
            Ok(s) => s,
            Err(f) => {
                if f.enter_error_state {
                    inst.set_phase(Phase::Error);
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
                inst.set_phase(Phase::Error);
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

pub fn fmi2GetTypesPlatform() -> fmi2String {
    c"default".as_ptr()
}

pub fn fmi2GetVersion() -> fmi2String {
    c"2.0".as_ptr()
}

pub unsafe fn fmi2SetDebugLogging<E: Exported>(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    const F: &str = "fmi2SetDebugLogging";
    with_instance::<E>(c, F, mask::SET_DEBUG_LOGGING, |i| {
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
pub(crate) unsafe fn opt_str(p: fmi2String) -> Option<String> {
    // SAFETY: as documented.
    (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
}

pub unsafe fn fmi2Instantiate<E: Exported>(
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
        // SAFETY: the master passes a valid `fmi2CallbackFunctions` (NULL was checked);
        // its logger field is nullable in our declaration.
        let cb: &Callbacks = unsafe { &*functions };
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
        let info = <E::Model as Model>::info();
        let interface = match fmuType {
            fmi2_type::CO_SIMULATION => Interface::CoSimulation,
            fmi2_type::MODEL_EXCHANGE if info.model_exchange.is_some() => Interface::ModelExchange,
            _ if info.model_exchange.is_some() => {
                return fail(&format!(
                    "fmi2Instantiate: fmuType = {fmuType}: {} supports Model Exchange (fmi2ModelExchange = 0) and Co-Simulation (fmi2CoSimulation = 1)",
                    info.identifier
                ));
            }
            _ => {
                return fail(&format!(
                    "fmi2Instantiate: fmuType = {fmuType}: {} supports Co-Simulation (fmi2CoSimulation = 1) only",
                    info.identifier
                ));
            }
        };
        let expected = <E::Model as Model>::info().guid();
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
        let inst = Instance::<E::Model>::with_interface(
            cname.clone(),
            interface,
            Sink::C { logger, env },
            loggingOn != fmi2False,
            resource_dir,
        );
        install_fork_handlers::<E>();
        register::<E>(inst, Some((logger, env))) as fmi2Component
    }));
    r.unwrap_or(ptr::null_mut())
}

/// The registry's write lock while the process forks, between the `pthread_atfork`
/// prepare handler and the parent or child handler.
struct ForkSlot<M: 'static>(UnsafeCell<Option<ForkGuard<Entry<M>>>>);

// SAFETY: only the fork handlers touch the slot, and glibc runs them under its own
// fork lock: one fork's prepare … parent/child sequence at a time, all in the forking
// thread (in the child, its copy).
unsafe impl<M: 'static> Sync for ForkSlot<M> {}

extern "C" fn before_fork<E: Exported>() {
    let r = E::registry();
    let guard = r.instances.lock_for_fork();
    // SAFETY: see `ForkSlot`.
    unsafe { *r.fork_slot.0.get() = Some(guard) };
}

extern "C" fn after_fork<E: Exported>() {
    // SAFETY: see `ForkSlot`; dropping the guard releases the lock.
    drop(unsafe { (*E::registry().fork_slot.0.get()).take() });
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
fn install_fork_handlers<E: Exported>() {
    E::registry().fork_handlers.call_once(|| {
        // Initialised here rather than on first use in a child: a fork while another
        // thread initialises them would leave the child waiting for the initialisation.
        let _ = <E::Model as Model>::info().guid();
        #[cfg(unix)]
        // SAFETY: the handlers are plain functions of this library; registering cannot
        // fail except for lack of memory, in which case fork simply stays as it was.
        unsafe {
            pthread_atfork(
                Some(before_fork::<E>),
                Some(after_fork::<E>),
                Some(after_fork::<E>),
            );
        }
    });
}

/// Registers an instance; returns its handle.
fn register<E: Exported>(
    inst: Instance<E::Model>,
    logger: Option<(LoggerFn, fmi2ComponentEnvironment)>,
) -> usize {
    E::registry().instances.insert(Entry {
        name: inst.name.clone(),
        logger,
        inst: Mutex::new(inst),
    })
}

/// Frees the instance and every FMU state it still owns. A handle that is not a live
/// instance (NULL, freed already, foreign) is ignored: the function returns nothing, and
/// FMI 2.0 leaves a double free to the FMU.
pub unsafe fn fmi2FreeInstance<E: Exported>(c: fmi2Component) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        let Some(entry) = E::registry().instances.remove(c as usize) else {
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

pub unsafe fn fmi2SetupExperiment<E: Exported>(
    c: fmi2Component,
    toleranceDefined: fmi2Boolean,
    tolerance: fmi2Real,
    startTime: fmi2Real,
    stopTimeDefined: fmi2Boolean,
    stopTime: fmi2Real,
) -> fmi2Status {
    with_instance::<E>(c, "fmi2SetupExperiment", mask::SETUP_EXPERIMENT, |i| {
        i.setup_experiment(
            (toleranceDefined != fmi2False).then_some(tolerance),
            startTime,
            (stopTimeDefined != fmi2False).then_some(stopTime),
        )
    })
}

pub unsafe fn fmi2EnterInitializationMode<E: Exported>(c: fmi2Component) -> fmi2Status {
    with_instance::<E>(
        c,
        "fmi2EnterInitializationMode",
        mask::ENTER_INITIALIZATION_MODE,
        Instance::<E::Model>::enter_initialization_mode,
    )
}

pub unsafe fn fmi2ExitInitializationMode<E: Exported>(c: fmi2Component) -> fmi2Status {
    with_instance::<E>(
        c,
        "fmi2ExitInitializationMode",
        mask::EXIT_INITIALIZATION_MODE,
        Instance::<E::Model>::exit_initialization_mode,
    )
}

pub unsafe fn fmi2Terminate<E: Exported>(c: fmi2Component) -> fmi2Status {
    with_instance::<E>(
        c,
        "fmi2Terminate",
        mask::TERMINATE,
        Instance::<E::Model>::terminate,
    )
}

pub unsafe fn fmi2Reset<E: Exported>(c: fmi2Component) -> fmi2Status {
    with_instance::<E>(
        c,
        "fmi2Reset",
        mask::NOT_IN_PROGRESS,
        Instance::<E::Model>::reset,
    )
}

// ---------------------------------------------------------------------------------------
// Getting and setting values
// ---------------------------------------------------------------------------------------

macro_rules! getter {
    ($fname:ident, $t:ty, $method:ident) => {
        pub unsafe fn $fname<E: Exported>(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *mut $t,
        ) -> fmi2Status {
            const F: &str = stringify!($fname);
            with_instance::<E>(c, F, mask::GET, |i| {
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
        pub unsafe fn $fname<E: Exported>(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *const $t,
        ) -> fmi2Status {
            const F: &str = stringify!($fname);
            with_instance::<E>(c, F, mask::SET, |i| {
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

pub unsafe fn fmi2GetString<E: Exported>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    with_instance::<E>(c, "fmi2GetString", mask::GET, |_| {
        no_strings(nvr, vr, value, "fmi2GetString")
    })
}

pub unsafe fn fmi2SetString<E: Exported>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    with_instance::<E>(c, "fmi2SetString", mask::SET, |_| {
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
pub(crate) unsafe fn read_slot(slot: *mut fmi2FMUstate) -> Option<usize> {
    // SAFETY: the caller's contract.
    let h = unsafe { *slot };
    (!h.is_null()).then_some(h as usize)
}

pub unsafe fn fmi2GetFMUstate<E: Exported>(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    const F: &str = "fmi2GetFMUstate";
    with_instance::<E>(c, F, mask::NOT_IN_PROGRESS, |i| {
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

pub unsafe fn fmi2SetFMUstate<E: Exported>(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    const F: &str = "fmi2SetFMUstate";
    with_instance::<E>(c, F, mask::NOT_IN_PROGRESS, |i| {
        if FMUstate.is_null() {
            return Err(Failure::rejected(format!("{F}: FMUstate is NULL")));
        }
        i.set_fmu_state(FMUstate as usize, F)
    })
}

pub unsafe fn fmi2FreeFMUstate<E: Exported>(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    const F: &str = "fmi2FreeFMUstate";
    with_instance::<E>(c, F, mask::NOT_IN_PROGRESS, |i| {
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

pub unsafe fn fmi2SerializedFMUstateSize<E: Exported>(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    const F: &str = "fmi2SerializedFMUstateSize";
    with_instance::<E>(c, F, mask::NOT_IN_PROGRESS, |i| {
        if size.is_null() {
            return Err(Failure::rejected(format!("{F}: size is NULL")));
        }
        let n = i.serialized_state(FMUstate as usize, F)?.len();
        // SAFETY: non-null out-pointer.
        unsafe { *size = n };
        Ok(fmi2Status::Ok)
    })
}

pub unsafe fn fmi2SerializeFMUstate<E: Exported>(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    const F: &str = "fmi2SerializeFMUstate";
    with_instance::<E>(c, F, mask::NOT_IN_PROGRESS, |i| {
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

pub unsafe fn fmi2DeSerializeFMUstate<E: Exported>(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    const F: &str = "fmi2DeSerializeFMUstate";
    with_instance::<E>(c, F, mask::NOT_IN_PROGRESS, |i| {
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
// Directional derivatives; not supported: input/output derivatives, asynchronous steps
// ---------------------------------------------------------------------------------------

pub unsafe fn fmi2GetDirectionalDerivative<E: Exported>(
    c: fmi2Component,
    vUnknown_ref: *const fmi2ValueReference,
    nUnknown: usize,
    vKnown_ref: *const fmi2ValueReference,
    nKnown: usize,
    dvKnown: *const fmi2Real,
    dvUnknown: *mut fmi2Real,
) -> fmi2Status {
    // The standard allows the call where fmi2GetReal is allowed (not in the instantiated
    // state): outside those states it is an illegal call sequence like any other.
    const F: &str = "fmi2GetDirectionalDerivative";
    with_instance::<E>(c, F, mask::GET, |i| {
        // SAFETY: FMI calling convention (arrays of the given lengths).
        let unknowns = unsafe { slice(vUnknown_ref, nUnknown, "vUnknown_ref[]", F) }?;
        // SAFETY: as above.
        let knowns = unsafe { slice(vKnown_ref, nKnown, "vKnown_ref[]", F) }?;
        // SAFETY: as above.
        let seed = unsafe { slice(dvKnown, nKnown, "dvKnown[]", F) }?;
        // SAFETY: as above.
        let out = unsafe { slice_mut(dvUnknown, nUnknown, "dvUnknown[]", F) }?;
        i.directional_derivative(unknowns, knowns, seed, out)
    })
}

pub unsafe fn fmi2SetRealInputDerivatives<E: Exported>(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> fmi2Status {
    with_instance::<E>(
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

pub unsafe fn fmi2GetRealOutputDerivatives<E: Exported>(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> fmi2Status {
    with_instance::<E>(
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

pub unsafe fn fmi2DoStep<E: Exported>(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    with_instance::<E>(c, "fmi2DoStep", mask::DO_STEP, |i| {
        i.do_step(currentCommunicationPoint, communicationStepSize)
    })
}

pub unsafe fn fmi2CancelStep<E: Exported>(c: fmi2Component) -> fmi2Status {
    // fmi2DoStep never returns fmi2Pending, so the state StepInProgress never occurs and
    // the mask rejects every call.
    with_instance::<E>(c, "fmi2CancelStep", mask::CANCEL_STEP, |_| {
        Err(Failure::rejected(
            "fmi2CancelStep: asynchronous steps are not supported",
        ))
    })
}

const DO_STEP_STATUS: c_int = fmi2_status_kind::DO_STEP_STATUS;
const PENDING_STATUS: c_int = fmi2_status_kind::PENDING_STATUS;
const LAST_SUCCESSFUL_TIME: c_int = fmi2_status_kind::LAST_SUCCESSFUL_TIME;
const TERMINATED: c_int = fmi2_status_kind::TERMINATED;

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

pub unsafe fn fmi2GetStatus<E: Exported>(
    c: fmi2Component,
    s: c_int,
    _value: *mut fmi2Status,
) -> fmi2Status {
    with_instance::<E>(c, "fmi2GetStatus", mask::GET_STATUS, |_| {
        status_not_available("fmi2GetStatus", s)
    })
}

pub unsafe fn fmi2GetRealStatus<E: Exported>(
    c: fmi2Component,
    s: c_int,
    value: *mut fmi2Real,
) -> fmi2Status {
    const F: &str = "fmi2GetRealStatus";
    with_instance::<E>(c, F, mask::GET_STATUS, |i| {
        if s == LAST_SUCCESSFUL_TIME {
            *out_ptr(value, F)? = i.time();
            Ok(fmi2Status::Ok)
        } else {
            status_not_available(F, s)
        }
    })
}

pub unsafe fn fmi2GetIntegerStatus<E: Exported>(
    c: fmi2Component,
    s: c_int,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    with_instance::<E>(c, "fmi2GetIntegerStatus", mask::GET_STATUS, |_| {
        status_not_available("fmi2GetIntegerStatus", s)
    })
}

pub unsafe fn fmi2GetBooleanStatus<E: Exported>(
    c: fmi2Component,
    s: c_int,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    const F: &str = "fmi2GetBooleanStatus";
    with_instance::<E>(c, F, mask::GET_STATUS, |_| {
        if s == TERMINATED {
            // The FMU never asks the master to stop.
            *out_ptr(value, F)? = fmi2False;
            Ok(fmi2Status::Ok)
        } else {
            status_not_available(F, s)
        }
    })
}

pub unsafe fn fmi2GetStringStatus<E: Exported>(
    c: fmi2Component,
    s: c_int,
    _value: *mut fmi2String,
) -> fmi2Status {
    with_instance::<E>(c, "fmi2GetStringStatus", mask::GET_STATUS, |_| {
        status_not_available("fmi2GetStringStatus", s)
    })
}

// ---------------------------------------------------------------------------------------
// Model Exchange (only for models that implement `ModelExchange`)
// ---------------------------------------------------------------------------------------

pub unsafe fn fmi2EnterEventMode<E: Exported>(c: fmi2Component) -> fmi2Status
where
    E::Model: ModelExchange,
{
    with_instance::<E>(
        c,
        "fmi2EnterEventMode",
        mask::ENTER_EVENT_MODE,
        Instance::<E::Model>::enter_event_mode,
    )
}

pub unsafe fn fmi2NewDiscreteStates<E: Exported>(
    c: fmi2Component,
    eventInfo: *mut fmi2EventInfo,
) -> fmi2Status
where
    E::Model: ModelExchange,
{
    const F: &str = "fmi2NewDiscreteStates";
    with_instance::<E>(c, F, mask::NEW_DISCRETE_STATES, |i| {
        let info = out_ptr(eventInfo, F)?;
        let u = i.new_discrete_states()?;
        *info = fmi2EventInfo {
            newDiscreteStatesNeeded: u.needs_update as fmi2Boolean,
            terminateSimulation: u.terminate as fmi2Boolean,
            nominalsOfContinuousStatesChanged: u.nominals_changed as fmi2Boolean,
            valuesOfContinuousStatesChanged: u.states_changed as fmi2Boolean,
            nextEventTimeDefined: u.next_event_time.is_some() as fmi2Boolean,
            nextEventTime: u.next_event_time.unwrap_or(0.0),
        };
        Ok(fmi2Status::Ok)
    })
}

pub unsafe fn fmi2EnterContinuousTimeMode<E: Exported>(c: fmi2Component) -> fmi2Status
where
    E::Model: ModelExchange,
{
    with_instance::<E>(
        c,
        "fmi2EnterContinuousTimeMode",
        mask::ENTER_CONTINUOUS_TIME_MODE,
        Instance::<E::Model>::enter_continuous_time_mode,
    )
}

pub unsafe fn fmi2CompletedIntegratorStep<E: Exported>(
    c: fmi2Component,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
    enterEventMode: *mut fmi2Boolean,
    terminateSimulation: *mut fmi2Boolean,
) -> fmi2Status
where
    E::Model: ModelExchange,
{
    const F: &str = "fmi2CompletedIntegratorStep";
    with_instance::<E>(c, F, mask::COMPLETED_INTEGRATOR_STEP, |i| {
        if enterEventMode.is_null() || terminateSimulation.is_null() {
            return Err(Failure::rejected(format!(
                "{F}: enterEventMode or terminateSimulation is NULL"
            )));
        }
        let enter = i.completed_integrator_step()?;
        // SAFETY: non-null out-pointers (FMI calling convention).
        unsafe {
            *enterEventMode = enter as fmi2Boolean;
            *terminateSimulation = fmi2False;
        }
        Ok(fmi2Status::Ok)
    })
}

pub unsafe fn fmi2SetTime<E: Exported>(c: fmi2Component, time: fmi2Real) -> fmi2Status
where
    E::Model: ModelExchange,
{
    with_instance::<E>(c, "fmi2SetTime", mask::SET_TIME, |i| i.set_time(time))
}

pub unsafe fn fmi2SetContinuousStates<E: Exported>(
    c: fmi2Component,
    x: *const fmi2Real,
    nx: usize,
) -> fmi2Status
where
    E::Model: ModelExchange,
{
    const F: &str = "fmi2SetContinuousStates";
    with_instance::<E>(c, F, mask::SET_CONTINUOUS_STATES, |i| {
        if x.is_null() {
            return Err(Failure::rejected(format!("{F}: x[] is NULL")));
        }
        // SAFETY: FMI calling convention: x has nx elements.
        let x = unsafe { slice(x, nx, "x[]", F) }?;
        i.set_continuous_states(x)
    })
}

macro_rules! me_getter {
    ($fname:ident, $mask:ident, $method:ident, $what:literal) => {
        pub unsafe fn $fname<E: Exported>(
            c: fmi2Component,
            out: *mut fmi2Real,
            n: usize,
        ) -> fmi2Status
        where
            E::Model: ModelExchange,
        {
            const F: &str = stringify!($fname);
            with_instance::<E>(c, F, mask::$mask, |i| {
                if out.is_null() {
                    return Err(Failure::rejected(format!("{F}: {} is NULL", $what)));
                }
                // SAFETY: FMI calling convention: the array has n elements.
                let out = unsafe { slice_mut(out, n, $what, F) }?;
                i.$method(out)
            })
        }
    };
}

me_getter!(
    fmi2GetDerivatives,
    GET_DERIVATIVES,
    derivatives,
    "derivatives[]"
);
me_getter!(
    fmi2GetEventIndicators,
    GET_EVENT_INDICATORS,
    event_indicators,
    "eventIndicators[]"
);
me_getter!(
    fmi2GetContinuousStates,
    GET_CONTINUOUS_STATES,
    continuous_states,
    "x[]"
);
me_getter!(
    fmi2GetNominalsOfContinuousStates,
    GET_NOMINALS,
    nominals,
    "x_nominal[]"
);

// The signatures follow the standard's function types. They are checked against fmi-rs's
// declarations where it matters, at the ABI: the integration tests (tests/fmu_*.rs) load
// this library and call every function through fmi-rs's function-pointer types.

#[cfg(test)]
mod tests {
    //! The generic layer on a model of a few lines: a gain `y = k u` with one parameter,
    //! one input and one output, and a `panic` input that makes the model panic.
    use super::*;
    use crate::codec::{Reader, Writer};
    use crate::{
        Causality, Context, ModelInfo, Start, StateFormat, UnitDef, VarInfo, VarType, Variability,
    };

    #[derive(Clone)]
    struct Gain {
        k: f64,
        u: f64,
    }

    fn var(vr: u32, name: &'static str, causality: Causality) -> VarInfo {
        VarInfo {
            name,
            vr,
            var_type: VarType::Real,
            causality,
            variability: if causality == Causality::Parameter {
                Variability::Fixed
            } else {
                Variability::Continuous
            },
            start: (causality != Causality::Output).then_some(Start::Real(1.0)),
            unit: None,
            display_unit: None,
            range: None,
            description: "test",
        }
    }

    static NO_UNITS: &[UnitDef] = &[];

    impl Model for Gain {
        fn info() -> &'static ModelInfo {
            static INFO: std::sync::OnceLock<ModelInfo> = std::sync::OnceLock::new();
            INFO.get_or_init(|| {
                ModelInfo::new(
                    "Gain",
                    "y = k u",
                    "0",
                    "MIT",
                    "test",
                    (0.0, 1.0, 0.1),
                    vec![
                        var(0, "k", Causality::Parameter),
                        var(1, "u", Causality::Input),
                        var(2, "y", Causality::Output),
                    ],
                    NO_UNITS,
                    &[],
                    "none",
                    StateFormat {
                        magic: *b"GAINTEST",
                        version: 1,
                    },
                )
            })
        }
        fn new() -> Self {
            Gain { k: 1.0, u: 1.0 }
        }
        fn get_real(&mut self, vr: u32, _: &Context) -> Result<f64, Failure> {
            Ok([self.k, self.u, self.k * self.u][vr as usize])
        }
        fn get_integer(&mut self, _: u32, _: &Context) -> Result<i32, Failure> {
            Err(Failure::rejected("no integers"))
        }
        fn get_boolean(&mut self, _: u32, _: &Context) -> Result<bool, Failure> {
            Err(Failure::rejected("no booleans"))
        }
        fn set_real(&mut self, values: &[(u32, f64)], _: &Context) -> Result<(), Failure> {
            for &(vr, x) in values {
                if vr == 0 {
                    self.k = x;
                } else {
                    assert!(x != 13.0, "unlucky input");
                    self.u = x;
                }
            }
            Ok(())
        }
        fn set_integer(&mut self, _: &[(u32, i32)], _: &Context) -> Result<(), Failure> {
            Ok(())
        }
        fn set_boolean(&mut self, _: &[(u32, bool)], _: &Context) -> Result<(), Failure> {
            Ok(())
        }
        fn exit_initialization_mode(&mut self, _: &Context) -> Result<(), Failure> {
            Ok(())
        }
        fn do_step(&mut self, _: f64, _: &Context) -> Result<(), Failure> {
            Ok(())
        }
        fn encode(&self, body: &mut Writer) -> u64 {
            body.f64(self.k);
            body.f64(self.u);
            0
        }
        fn decode(&self, r: &mut Reader, _: u64, _: &Context) -> Result<Self, String> {
            Ok(Gain {
                k: r.f64()?,
                u: r.f64()?,
            })
        }
        fn check_restored(&self, _: &Self, _: &Context, _: bool) -> Result<(), String> {
            Ok(())
        }
    }

    static REGISTRY: Registry<Gain> = Registry::new();
    struct GainExports;
    impl Exported for GainExports {
        type Model = Gain;
        fn registry() -> &'static Registry<Gain> {
            &REGISTRY
        }
    }

    fn registered() -> fmi2Component {
        register::<GainExports>(
            Instance::new(c"t".into(), Sink::Memory(vec![]), false, None),
            None,
        ) as fmi2Component
    }

    fn phase_and_messages(c: fmi2Component) -> (Phase, Vec<String>) {
        let e = REGISTRY.instances.get(c as usize).unwrap();
        let i = e.inst.lock().unwrap();
        (i.phase(), i.messages())
    }

    #[test]
    fn a_panic_in_the_model_becomes_an_error_and_the_error_state() {
        let c = registered();
        let vr = [1u32];
        // SAFETY: arrays of one element; the handle is live.
        let s = unsafe { fmi2SetReal::<GainExports>(c, vr.as_ptr(), 1, [13.0].as_ptr()) };
        assert_eq!(s, fmi2Status::Error);
        let (phase, msgs) = phase_and_messages(c);
        assert_eq!(phase, Phase::Error);
        assert!(
            msgs.iter()
                .any(|m| m.contains("fmi2SetReal: internal error (unlucky input)")),
            "{msgs:?}"
        );
        // In the Error state only reset/free/get/state functions are allowed.
        assert_eq!(
            with_instance::<GainExports>(c, "fmi2DoStep", mask::DO_STEP, |_| Ok(fmi2Status::Ok)),
            fmi2Status::Error
        );
        // SAFETY: the live handle.
        unsafe {
            assert_eq!(fmi2Reset::<GainExports>(c), fmi2Status::Ok);
            fmi2FreeInstance::<GainExports>(c);
        }
    }

    #[test]
    fn the_description_decides_what_may_be_set() {
        let c = registered();
        // SAFETY: arrays of the given lengths; the handle is live.
        unsafe {
            assert_eq!(
                fmi2EnterInitializationMode::<GainExports>(c),
                fmi2Status::Ok
            );
            assert_eq!(fmi2ExitInitializationMode::<GainExports>(c), fmi2Status::Ok);
            // The output cannot be set, the fixed parameter not after initialisation, the
            // input can; NaN never.
            for (vr, x, ok) in [
                (2u32, 1.0, false),
                (0, 2.0, false),
                (1, 3.0, true),
                (1, f64::NAN, false),
            ] {
                let s = fmi2SetReal::<GainExports>(c, [vr].as_ptr(), 1, [x].as_ptr());
                assert_eq!(s == fmi2Status::Ok, ok, "vr {vr} = {x}");
            }
            let mut y = [0.0];
            assert_eq!(
                fmi2GetReal::<GainExports>(c, [2u32].as_ptr(), 1, y.as_mut_ptr()),
                fmi2Status::Ok
            );
            assert_eq!(y[0], 3.0);
            // An unknown value reference and an Integer get are refused by the layer.
            let mut i = [0];
            assert_eq!(
                fmi2GetInteger::<GainExports>(c, [0u32].as_ptr(), 1, i.as_mut_ptr()),
                fmi2Status::Error
            );
            assert_eq!(
                fmi2GetReal::<GainExports>(c, [7u32].as_ptr(), 1, y.as_mut_ptr()),
                fmi2Status::Error
            );
            fmi2FreeInstance::<GainExports>(c);
        }
        let msgs = {
            let c = registered();
            let m = phase_and_messages(c).1;
            // SAFETY: the live handle.
            unsafe { fmi2FreeInstance::<GainExports>(c) };
            m
        };
        assert!(msgs.is_empty());
    }

    #[test]
    fn foreign_freed_and_reentrant_handles_are_rejected() {
        let mut junk = [0u64; 64];
        let c = junk.as_mut_ptr() as fmi2Component;
        assert_eq!(
            with_instance::<GainExports>(c, "fmi2Test", mask::ANY, |_| Ok(fmi2Status::Ok)),
            fmi2Status::Error
        );
        assert!(
            junk.iter().all(|&w| w == 0),
            "foreign memory is not touched"
        );
        let c = registered();
        // SAFETY: handles only.
        unsafe {
            fmi2FreeInstance::<GainExports>(c);
            // Use after free and double free: unknown handle.
            assert_eq!(
                fmi2EnterInitializationMode::<GainExports>(c),
                fmi2Status::Error
            );
            fmi2FreeInstance::<GainExports>(c);
        }
        // A call from inside another call on the same instance (e.g. from the logger)
        // gets fmi2Error instead of a second &mut to the instance.
        let c = registered();
        let outer = with_instance::<GainExports>(c, "fmi2Outer", mask::ANY, |_| {
            let s = with_instance::<GainExports>(c, "fmi2Inner", mask::ANY, |_| Ok(fmi2Status::Ok));
            assert_eq!(s, fmi2Status::Error);
            Ok(fmi2Status::Ok)
        });
        assert_eq!(outer, fmi2Status::Ok);
        // SAFETY: the instance made above.
        unsafe { fmi2FreeInstance::<GainExports>(c) };
    }
}
