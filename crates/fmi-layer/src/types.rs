//! The C types of the FMI 2.0 interface that the exported functions use (FMI 2.0.4,
//! `fmi2TypesPlatform.h` and `fmi2FunctionTypes.h`), declared here instead of taken from
//! `fmi-rs`.
//!
//! Why by hand: these are a few dozen lines fixed by the standard, while `fmi-rs` is an
//! importer (model-description parsing, zip, templates) with about a hundred crates behind
//! it. The cdylib is loaded into other programs; it should carry the core and nothing
//! else. `fmi-rs` stays where an importer belongs: `fmu-build` and the tests, which also
//! check that these declarations have the layout of `fmi-rs`'s
//! (the unit test below; the integration tests call every exported function through
//! `fmi-rs`'s function-pointer types).
//!
//! Enumerations that the master passes in (`fmi2Type`, `fmi2StatusKind`) are read as
//! `c_int` by the exported functions: an out-of-range value in a Rust enum would be
//! undefined behaviour. [`fmi2Status`] is only ever produced by this library, and read by
//! it from a state it wrote itself, so a Rust enum is sound there.
#![allow(non_camel_case_types, non_upper_case_globals)]

use std::ffi::{c_char, c_int, c_void};

pub type fmi2Real = f64;
pub type fmi2Integer = c_int;
pub type fmi2Boolean = c_int;
pub type fmi2String = *const c_char;
/// `char` in the standard; unsigned here so that state bytes copy without casts (same size and ABI).
pub type fmi2Byte = u8;
pub type fmi2ValueReference = u32;
/// Opaque to the master; here a handle into the instance table, never an address.
pub type fmi2Component = *mut c_void;
/// The master's pointer, only ever passed back to its logger.
pub type fmi2ComponentEnvironment = *mut c_void;
/// Opaque to the master; here a handle owned by its instance.
pub type fmi2FMUstate = *mut c_void;

pub const fmi2True: fmi2Boolean = 1;
pub const fmi2False: fmi2Boolean = 0;

/// Return status of every function. `{:?}` prints the C name (`fmi2OK` …), as the log
/// messages quote it.
#[repr(C)]
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum fmi2Status {
    Ok = 0,
    Warning = 1,
    Discard = 2,
    Error = 3,
    Fatal = 4,
    Pending = 5,
}

impl std::fmt::Debug for fmi2Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            fmi2Status::Ok => "fmi2OK",
            fmi2Status::Warning => "fmi2Warning",
            fmi2Status::Discard => "fmi2Discard",
            fmi2Status::Error => "fmi2Error",
            fmi2Status::Fatal => "fmi2Fatal",
            fmi2Status::Pending => "fmi2Pending",
        })
    }
}

/// Values of the `fmuType` argument of `fmi2Instantiate` (received as `c_int`).
/// `fmi2EventInfo` of `fmi2NewDiscreteStates` (FMI 2.0.4, section 3.2.2), with the
/// standard's field names.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
#[allow(non_snake_case)]
pub struct fmi2EventInfo {
    pub newDiscreteStatesNeeded: fmi2Boolean,
    pub terminateSimulation: fmi2Boolean,
    pub nominalsOfContinuousStatesChanged: fmi2Boolean,
    pub valuesOfContinuousStatesChanged: fmi2Boolean,
    pub nextEventTimeDefined: fmi2Boolean,
    pub nextEventTime: fmi2Real,
}

pub mod fmi2_type {
    use std::ffi::c_int;
    pub const MODEL_EXCHANGE: c_int = 0;
    pub const CO_SIMULATION: c_int = 1;
}

/// Values of the `fmi2StatusKind` argument of the `fmi2Get*Status` functions (received as
/// `c_int`).
pub mod fmi2_status_kind {
    use std::ffi::c_int;
    pub const DO_STEP_STATUS: c_int = 0;
    pub const PENDING_STATUS: c_int = 1;
    pub const LAST_SUCCESSFUL_TIME: c_int = 2;
    pub const TERMINATED: c_int = 3;
}

/// The logger. C-variadic in the standard; this library only ever calls it with a message
/// that has no conversion specifiers left (every `%` escaped), so no variadic arguments
/// are passed.
pub type fmi2CallbackLogger = unsafe extern "C" fn(
    fmi2ComponentEnvironment,
    fmi2String,
    fmi2Status,
    fmi2String,
    fmi2String,
    ...
);

/// `fmi2CallbackFunctions` with every function pointer nullable, so that a NULL logger can
/// be detected before it is called (reading NULL into a non-nullable fn pointer type is
/// undefined behaviour). `Option<fn>` has the layout of a C function pointer.
#[repr(C)]
pub struct fmi2CallbackFunctions {
    pub logger: Option<fmi2CallbackLogger>,
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    pub step_finished: Option<unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2Status)>,
    pub component_environment: fmi2ComponentEnvironment,
}

#[cfg(test)]
mod tests {
    use super::*;
    use fmi_rs::fmi2::types as theirs;
    use std::mem::{align_of, size_of};

    fn same_layout<A, B>() -> bool {
        size_of::<A>() == size_of::<B>() && align_of::<A>() == align_of::<B>()
    }

    #[test]
    fn c_types_match_fmi_rs() {
        assert!(same_layout::<
            fmi2CallbackFunctions,
            theirs::fmi2CallbackFunctions,
        >());
        assert!(same_layout::<fmi2Status, theirs::fmi2Status>());
        assert!(same_layout::<fmi2Real, theirs::fmi2Real>());
        assert!(same_layout::<fmi2Integer, theirs::fmi2Integer>());
        assert!(same_layout::<fmi2Boolean, theirs::fmi2Boolean>());
        assert!(same_layout::<fmi2Byte, theirs::fmi2Byte>());
        assert!(same_layout::<fmi2ValueReference, theirs::fmi2ValueReference>());
        assert_eq!(fmi2True, theirs::fmi2True);
        assert_eq!(fmi2False, theirs::fmi2False);
        for (ours, theirs) in [
            (fmi2Status::Ok, theirs::fmi2Status::Ok),
            (fmi2Status::Warning, theirs::fmi2Status::Warning),
            (fmi2Status::Discard, theirs::fmi2Status::Discard),
            (fmi2Status::Error, theirs::fmi2Status::Error),
            (fmi2Status::Fatal, theirs::fmi2Status::Fatal),
            (fmi2Status::Pending, theirs::fmi2Status::Pending),
        ] {
            assert_eq!(ours as i32, theirs as i32);
            assert_eq!(format!("{ours:?}"), format!("{theirs:?}"));
        }
        assert_eq!(
            fmi2_type::CO_SIMULATION,
            theirs::fmi2Type::CoSimulation as c_int
        );
        assert_eq!(
            fmi2_type::MODEL_EXCHANGE,
            theirs::fmi2Type::ModelExchange as c_int
        );
        use theirs::fmi2StatusKind as K;
        assert_eq!(fmi2_status_kind::DO_STEP_STATUS, K::DoStepStatus as c_int);
        assert_eq!(fmi2_status_kind::PENDING_STATUS, K::PendingStatus as c_int);
        assert_eq!(
            fmi2_status_kind::LAST_SUCCESSFUL_TIME,
            K::LastSuccessfulTime as c_int
        );
        assert_eq!(fmi2_status_kind::TERMINATED, K::Terminated as c_int);
    }
}
