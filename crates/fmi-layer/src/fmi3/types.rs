//! The C types of the FMI 3.0 interface that the exported functions use (FMI 3.0,
//! `fmi3PlatformTypes.h` and `fmi3FunctionTypes.h`), declared here for the same reason as
//! the FMI 2.0 ones in [`crate::types`]: a few dozen lines fixed by the standard, against an
//! importer crate with its dependencies in a library that other programs load.
//!
//! `fmi3Boolean` is C's `bool`. It is received as `u8`, never as Rust's `bool`: a master
//! that passes any other byte than 0 or 1 would make a Rust `bool` undefined behaviour, and
//! here any non-zero byte is true. For the same reason the enumerations a master passes in
//! are `c_int`.
#![allow(non_camel_case_types, non_upper_case_globals)]

use std::ffi::{c_char, c_void};

pub type fmi3Float64 = f64;
pub type fmi3Float32 = f32;
pub type fmi3Int8 = i8;
pub type fmi3UInt8 = u8;
pub type fmi3Int16 = i16;
pub type fmi3UInt16 = u16;
pub type fmi3Int32 = i32;
pub type fmi3UInt32 = u32;
pub type fmi3Int64 = i64;
pub type fmi3UInt64 = u64;
/// C `bool`, read as a byte (see the module documentation).
pub type fmi3Boolean = u8;
pub type fmi3Char = c_char;
pub type fmi3String = *const c_char;
pub type fmi3Byte = u8;
pub type fmi3Binary = *const fmi3Byte;
pub type fmi3Clock = u8;
pub type fmi3ValueReference = u32;
/// Opaque to the master; here a handle into the instance table, never an address.
pub type fmi3Instance = *mut c_void;
/// The master's pointer, only ever passed back to its callbacks.
pub type fmi3InstanceEnvironment = *mut c_void;
/// Opaque to the master; here a handle owned by its instance.
pub type fmi3FMUState = *mut c_void;

pub const fmi3True: fmi3Boolean = 1;
pub const fmi3False: fmi3Boolean = 0;

/// Return status of every function. `{:?}` prints the C name.
#[repr(C)]
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum fmi3Status {
    Ok = 0,
    Warning = 1,
    Discard = 2,
    Error = 3,
    Fatal = 4,
}

impl std::fmt::Debug for fmi3Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            fmi3Status::Ok => "fmi3OK",
            fmi3Status::Warning => "fmi3Warning",
            fmi3Status::Discard => "fmi3Discard",
            fmi3Status::Error => "fmi3Error",
            fmi3Status::Fatal => "fmi3Fatal",
        })
    }
}

impl From<crate::types::fmi2Status> for fmi3Status {
    /// The generic instance reports FMI 2.0 statuses; the codes 0–4 mean the same in both
    /// versions (fmi2Pending, which FMI 3.0 lacks, is never produced by the layer).
    fn from(s: crate::types::fmi2Status) -> fmi3Status {
        use crate::types::fmi2Status as S2;
        match s {
            S2::Ok => fmi3Status::Ok,
            S2::Warning => fmi3Status::Warning,
            S2::Discard => fmi3Status::Discard,
            S2::Error | S2::Pending => fmi3Status::Error,
            S2::Fatal => fmi3Status::Fatal,
        }
    }
}

/// `fmi3LogMessageCallback`. Not variadic in FMI 3.0: the message is plain text.
pub type fmi3LogMessageCallback =
    unsafe extern "C" fn(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String);

/// `fmi3IntermediateUpdateCallback`: instance environment, intermediateUpdateTime,
/// intermediateVariableSetRequested, intermediateVariableGetAllowed,
/// intermediateStepFinished, canReturnEarly, then the master's answers
/// earlyReturnRequested and earlyReturnTime.
pub type fmi3IntermediateUpdateCallback = unsafe extern "C" fn(
    fmi3InstanceEnvironment,
    fmi3Float64,
    fmi3Boolean,
    fmi3Boolean,
    fmi3Boolean,
    fmi3Boolean,
    *mut fmi3Boolean,
    *mut fmi3Float64,
);

/// `fmi3DependencyKind` (written by `fmi3GetVariableDependencies`, which this layer does
/// not provide; declared for the signature).
pub type fmi3DependencyKind = std::ffi::c_int;
/// `fmi3IntervalQualifier` (clocks; declared for the signatures).
pub type fmi3IntervalQualifier = std::ffi::c_int;

#[cfg(test)]
mod tests {
    use super::*;
    use fmi_rs::fmi3::types as theirs;
    use std::mem::{align_of, size_of};

    fn same_layout<A, B>() -> bool {
        size_of::<A>() == size_of::<B>() && align_of::<A>() == align_of::<B>()
    }

    #[test]
    fn c_types_match_fmi_rs() {
        assert!(same_layout::<fmi3Status, theirs::fmi3Status>());
        assert!(same_layout::<fmi3Boolean, theirs::fmi3Boolean>());
        assert!(same_layout::<fmi3Float64, theirs::fmi3Float64>());
        assert!(same_layout::<fmi3Int32, theirs::fmi3Int32>());
        assert!(same_layout::<fmi3Int64, theirs::fmi3Int64>());
        assert!(same_layout::<fmi3ValueReference, theirs::fmi3ValueReference>());
        assert!(same_layout::<
            fmi3IntermediateUpdateCallback,
            theirs::fmi3IntermediateUpdateCallback,
        >());
        for (ours, theirs) in [
            (fmi3Status::Ok, theirs::fmi3Status::Ok),
            (fmi3Status::Warning, theirs::fmi3Status::Warning),
            (fmi3Status::Discard, theirs::fmi3Status::Discard),
            (fmi3Status::Error, theirs::fmi3Status::Error),
            (fmi3Status::Fatal, theirs::fmi3Status::Fatal),
        ] {
            assert_eq!(ours as i32, theirs as i32);
            assert_eq!(format!("{ours:?}"), format!("{theirs:?}"));
        }
    }
}
