//! Table-driven conformance with the FMI 2.0 Co-Simulation state machine: every exported
//! function, called with valid arguments, in every state the FMU can be in (instantiated,
//! initialisation mode, step complete, step failed, terminated, error), through the real
//! shared library (libloading).
//!
//! The expected table is written down here from the standard (FMI 2.0.4, section 4.2.4,
//! the table of functions per state), independently of the FMU's own `mask` module. For
//! each cell: an illegal call returns fmi2Error, logs "Illegal call sequence" and leaves
//! the state unchanged; a legal call does what it should (fmi2OK, or for the functions the
//! FMU does not support, fmi2Error with the reason and no "Illegal call sequence") and
//! moves the state machine as the standard says. Nothing crashes.

use crate::fmu_common::{Api, Fmu, cdylib_path};
use crate::fmu_harness::{ALL_STATES, St, contains, phase_of, reach, real_vrs, vr_of};
use fmi_rs::fmi2::types::*;
use std::ffi::{CStr, CString};
use std::sync::OnceLock;

fn api() -> &'static Api {
    static API: OnceLock<Api> = OnceLock::new();
    API.get_or_init(|| Api::load(&cdylib_path()))
}

/// The enum of the 33 functions under test and the list of all of them, from one list of
/// names.
macro_rules! functions {
    ($($name:ident),* $(,)?) => {
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        enum F {
            $($name),*
        }
        const FUNCTIONS: &[F] = &[$(F::$name),*];
    };
}

functions![
    GetTypesPlatform,
    GetVersion,
    SetDebugLogging,
    FreeInstance,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetReal,
    GetInteger,
    GetBoolean,
    GetString,
    SetReal,
    SetInteger,
    SetBoolean,
    SetString,
    GetFMUstate,
    SetFMUstate,
    FreeFMUstate,
    SerializedFMUstateSize,
    SerializeFMUstate,
    DeSerializeFMUstate,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
    GetRealStatus,
    GetIntegerStatus,
    GetBooleanStatus,
    GetStringStatus,
];

/// States in which the standard allows `f` (the FMU never enters StepInProgress,
/// StepCanceled or Fatal, so they are left out of the table).
fn allowed(f: F) -> &'static [St] {
    use F::*;
    use St::*;
    const ALL: &[St] = &ALL_STATES;
    const NOT_INSTANTIATED: &[St] = &[
        InitializationMode,
        StepComplete,
        StepFailed,
        Terminated,
        Error,
    ];
    match f {
        GetTypesPlatform | GetVersion | SetDebugLogging => ALL,
        FreeInstance | Reset => ALL,
        GetFMUstate
        | SetFMUstate
        | FreeFMUstate
        | SerializedFMUstateSize
        | SerializeFMUstate
        | DeSerializeFMUstate => ALL,
        SetupExperiment | EnterInitializationMode => &[Instantiated],
        ExitInitializationMode => &[InitializationMode],
        Terminate => &[StepComplete, StepFailed],
        GetReal | GetInteger | GetBoolean | GetString => NOT_INSTANTIATED,
        GetDirectionalDerivative => NOT_INSTANTIATED,
        SetReal | SetInteger | SetBoolean | SetString => {
            &[Instantiated, InitializationMode, StepComplete]
        }
        SetRealInputDerivatives => &[Instantiated, InitializationMode, StepComplete],
        GetRealOutputDerivatives => &[StepComplete, StepFailed, Terminated, Error],
        DoStep => &[StepComplete],
        CancelStep => &[], // StepInProgress only: never reached
        GetStatus | GetRealStatus | GetIntegerStatus | GetBooleanStatus | GetStringStatus => {
            &[StepComplete, StepFailed, Terminated]
        }
    }
}

/// What a legal call returns: OK, or fmi2Error with a reason (the functions the FMU does
/// not support, and status kinds it cannot answer).
fn legal_outcome(f: F) -> Result<(), &'static str> {
    use F::*;
    match f {
        SetRealInputDerivatives => Err("not supported"),
        GetRealOutputDerivatives => Err("not supported"),
        GetStatus | GetIntegerStatus | GetStringStatus => Err("not available"),
        _ => Ok(()),
    }
}

/// The state after a legal, successful call in state `st`.
fn next_state(f: F, st: St) -> St {
    use F::*;
    match f {
        EnterInitializationMode => St::InitializationMode,
        ExitInitializationMode | DoStep => St::StepComplete,
        Terminate => St::Terminated,
        Reset => St::Instantiated,
        _ => st,
    }
}

/// Calls `f` on `fmu` with valid arguments. `None` for the functions without a status.
fn call(fmu: &Fmu, f: F) -> Option<fmi2Status> {
    let a = fmu.api;
    let c = fmu.c;
    // SAFETY: a live instance and valid arguments throughout.
    unsafe {
        Some(match f {
            F::GetTypesPlatform => {
                assert_eq!(CStr::from_ptr((a.fmi2GetTypesPlatform)()), c"default");
                return None;
            }
            F::GetVersion => {
                assert_eq!(CStr::from_ptr((a.fmi2GetVersion)()), c"2.0");
                return None;
            }
            F::FreeInstance => unreachable!("tested on its own"),
            F::SetDebugLogging => {
                let cat = CString::new("logEvents").unwrap();
                let p = [cat.as_ptr()];
                (a.fmi2SetDebugLogging)(c, 1, 1, p.as_ptr())
            }
            F::SetupExperiment => (a.fmi2SetupExperiment)(c, 0, 0.0, 0.0, 1, 1.0),
            F::EnterInitializationMode => (a.fmi2EnterInitializationMode)(c),
            F::ExitInitializationMode => (a.fmi2ExitInitializationMode)(c),
            F::Terminate => (a.fmi2Terminate)(c),
            F::Reset => (a.fmi2Reset)(c),
            F::GetReal => {
                let vrs = real_vrs();
                let mut out = vec![f64::NAN; vrs.len()];
                let s = (a.fmi2GetReal)(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr());
                if s == fmi2Status::Ok {
                    assert!(out.iter().all(|x| x.is_finite()), "{out:?}");
                }
                s
            }
            F::GetInteger => {
                let vrs = [vr_of("contact"), vr_of("teeth_pinion")];
                let mut out = [i32::MIN; 2];
                let s = (a.fmi2GetInteger)(c, vrs.as_ptr(), 2, out.as_mut_ptr());
                if s == fmi2Status::Ok {
                    assert!((-1..=1).contains(&out[0]) && out[1] == 27, "{out:?}");
                }
                s
            }
            F::GetBoolean => {
                let vrs = [vr_of("bearings_locked")];
                let mut out = [7];
                let s = (a.fmi2GetBoolean)(c, vrs.as_ptr(), 1, out.as_mut_ptr());
                if s == fmi2Status::Ok {
                    assert_eq!(out[0], 0);
                }
                s
            }
            F::GetString => {
                let mut out: [fmi2String; 1] = [std::ptr::null()];
                (a.fmi2GetString)(c, [0u32].as_ptr(), 0, out.as_mut_ptr())
            }
            // An input: settable wherever setting is legal.
            F::SetReal => (a.fmi2SetReal)(c, [vr_of("drive_torque")].as_ptr(), 1, [10.0].as_ptr()),
            // The FMU has no Integer/Boolean/String inputs: nvr = 0 tests the state check
            // alone (fixed parameters after initialisation are in tests/fmu/bad_arguments.rs).
            F::SetInteger => (a.fmi2SetInteger)(c, [0u32].as_ptr(), 0, [0].as_ptr()),
            F::SetBoolean => (a.fmi2SetBoolean)(c, [0u32].as_ptr(), 0, [0].as_ptr()),
            F::SetString => (a.fmi2SetString)(c, [0u32].as_ptr(), 0, [c"x".as_ptr()].as_ptr()),
            F::GetFMUstate => {
                let mut s: fmi2FMUstate = std::ptr::null_mut();
                let st = (a.fmi2GetFMUstate)(c, &mut s);
                if st == fmi2Status::Ok {
                    fmu.free_state(s);
                }
                st
            }
            F::SetFMUstate => {
                let s = fmu.get_state();
                let st = (a.fmi2SetFMUstate)(c, s);
                fmu.free_state(s);
                st
            }
            F::FreeFMUstate => {
                let mut s = fmu.get_state();
                let st = (a.fmi2FreeFMUstate)(c, &mut s);
                assert!(s.is_null());
                st
            }
            F::SerializedFMUstateSize => {
                let s = fmu.get_state();
                let mut n = 0usize;
                let st = (a.fmi2SerializedFMUstateSize)(c, s, &mut n);
                assert!(n > crate::fmu_harness::HEADER_LEN);
                fmu.free_state(s);
                st
            }
            F::SerializeFMUstate => {
                let s = fmu.get_state();
                let mut n = 0usize;
                assert_eq!((a.fmi2SerializedFMUstateSize)(c, s, &mut n), fmi2Status::Ok);
                let mut buf = vec![0u8; n];
                let st = (a.fmi2SerializeFMUstate)(c, s, buf.as_mut_ptr(), n);
                fmu.free_state(s);
                st
            }
            F::DeSerializeFMUstate => {
                let s = fmu.get_state();
                let b = fmu.serialize(s);
                fmu.free_state(s);
                let mut d: fmi2FMUstate = std::ptr::null_mut();
                let st = (a.fmi2DeSerializeFMUstate)(c, b.as_ptr(), b.len(), &mut d);
                if st == fmi2Status::Ok {
                    fmu.free_state(d);
                }
                st
            }
            F::GetDirectionalDerivative => {
                let (u, k) = ([vr_of("mesh_force")], [vr_of("drive_torque")]);
                let mut dv = [0.0];
                (a.fmi2GetDirectionalDerivative)(
                    c,
                    u.as_ptr(),
                    1,
                    k.as_ptr(),
                    1,
                    [1.0].as_ptr(),
                    dv.as_mut_ptr(),
                )
            }
            F::SetRealInputDerivatives => (a.fmi2SetRealInputDerivatives)(
                c,
                [vr_of("drive_torque")].as_ptr(),
                1,
                [1].as_ptr(),
                [0.0].as_ptr(),
            ),
            F::GetRealOutputDerivatives => {
                let mut v = [0.0];
                (a.fmi2GetRealOutputDerivatives)(
                    c,
                    [vr_of("mesh_force")].as_ptr(),
                    1,
                    [1].as_ptr(),
                    v.as_mut_ptr(),
                )
            }
            F::DoStep => (a.fmi2DoStep)(c, fmu.time(), 1e-4, 0),
            F::CancelStep => (a.fmi2CancelStep)(c),
            F::GetStatus => {
                let mut v = fmi2Status::Fatal;
                (a.fmi2GetStatus)(c, fmi2StatusKind::DoStepStatus, &mut v)
            }
            F::GetRealStatus => {
                let mut v = f64::NAN;
                let s = (a.fmi2GetRealStatus)(c, fmi2StatusKind::LastSuccessfulTime, &mut v);
                if s == fmi2Status::Ok {
                    assert!(v.is_finite() && v >= 0.0, "{v}");
                }
                s
            }
            F::GetIntegerStatus => {
                let mut v = 0;
                (a.fmi2GetIntegerStatus)(c, fmi2StatusKind::PendingStatus, &mut v)
            }
            F::GetBooleanStatus => {
                let mut v = 7;
                let s = (a.fmi2GetBooleanStatus)(c, fmi2StatusKind::Terminated, &mut v);
                if s == fmi2Status::Ok {
                    assert_eq!(v, 0, "the FMU never asks to terminate");
                }
                s
            }
            F::GetStringStatus => {
                let mut v: fmi2String = std::ptr::null();
                (a.fmi2GetStringStatus)(c, fmi2StatusKind::PendingStatus, &mut v)
            }
        })
    }
}

#[test]
fn every_function_in_every_state() {
    let mut cells = 0;
    let mut illegal = 0;
    for &st in &ALL_STATES {
        for &f in FUNCTIONS {
            if f == F::FreeInstance {
                continue;
            }
            let fmu = api().instantiate("conformance");
            reach(&fmu, st);
            let legal = allowed(f).contains(&st);
            let status = call(&fmu, f);
            let msgs = fmu.messages();
            let ctx = format!("{f:?} in {st:?}: {status:?} {msgs:?}");
            cells += 1;
            let Some(status) = status else {
                continue; // no component, no status: checked inside `call`
            };
            let illegal_logged = contains(&msgs, "Illegal call sequence");
            if legal {
                match legal_outcome(f) {
                    Ok(()) => assert_eq!(status, fmi2Status::Ok, "{ctx}"),
                    Err(reason) => {
                        assert_eq!(status, fmi2Status::Error, "{ctx}");
                        assert!(contains(&msgs, reason), "{ctx}");
                    }
                }
                assert!(!illegal_logged, "{ctx}");
                let want = if status == fmi2Status::Ok {
                    next_state(f, st)
                } else {
                    st
                };
                assert_eq!(phase_of(&fmu), want as u32, "{ctx}");
            } else {
                illegal += 1;
                assert_eq!(status, fmi2Status::Error, "{ctx}");
                assert!(illegal_logged, "{ctx}");
                // The message names the function.
                let name = format!("fmi2{f:?}:");
                assert!(contains(&msgs, &name), "{ctx}");
                assert_eq!(
                    phase_of(&fmu),
                    st as u32,
                    "an illegal call changes nothing: {ctx}"
                );
            }
        }
    }
    // 6 states x 32 functions with a component (+ FreeInstance below).
    assert_eq!(cells, 6 * 32);
    assert!(illegal > 60, "{illegal}");
    eprintln!("conformance: {cells} cells, {illegal} illegal");
}

#[test]
fn free_instance_works_in_every_state_and_kills_the_handle() {
    for &st in &ALL_STATES {
        let fmu = api().instantiate("free");
        reach(&fmu, st);
        // A state the master forgot to free: fmi2FreeInstance frees it with the instance.
        let _forgotten = fmu.get_state();
        let c = fmu.c;
        // SAFETY: the handle is used after free on purpose: the FMU looks it up.
        unsafe {
            (api().fmi2FreeInstance)(c);
            assert_eq!((api().fmi2DoStep)(c, 0.0, 1e-4, 0), fmi2Status::Error);
            assert_eq!((api().fmi2Reset)(c), fmi2Status::Error);
        }
        // The logger of a freed instance is not called any more.
        assert!(fmu.messages().is_empty(), "{st:?}: {:?}", fmu.messages());
        // Drop calls fmi2FreeInstance a second time: a no-op.
        drop(fmu);
    }
}

#[test]
fn reset_from_every_state_equals_a_fresh_instance() {
    let fresh = {
        let f = api().instantiate("fresh");
        f.initialize();
        f.run(0.0, 1e-4, 5);
        f.all_reals()
    };
    for &st in &ALL_STATES {
        let fmu = api().instantiate("reset");
        reach(&fmu, st);
        // SAFETY: a live instance.
        assert_eq!(unsafe { (api().fmi2Reset)(fmu.c) }, fmi2Status::Ok);
        assert_eq!(phase_of(&fmu), St::Instantiated as u32);
        fmu.initialize();
        fmu.run(0.0, 1e-4, 5);
        assert_eq!(
            fmu.all_reals(),
            fresh,
            "reset from {st:?} gives a fresh instance"
        );
    }
}
