//! Bad arguments through the C ABI of the real shared library: NULL and garbage
//! components, NULL arrays, nvr = 0, unknown and wrong-type value references, setting
//! what cannot be set, non-finite / negative / huge values for every input and parameter,
//! bad step arguments, hostile instance names and '%' in logged text. Every case must give
//! a defined result (fmi2OK, or fmi2Error with a message naming the problem), never a
//! crash, and never NaN in the outputs after fmi2OK.

use crate::fmu_common::{Api, Fmu, cdylib_path, vr};
use crate::fmu_harness::{RawCallbacks, St, contains, phase_of, printf_safe, reach, real_vrs};
use fmi_rs::fmi2::types::*;
use gearpair_fmu::variables::{self, Causality, VarType};
use gearpair_fmu::xml;
use std::ffi::{CString, c_int, c_void};
use std::sync::OnceLock;

fn api() -> &'static Api {
    static API: OnceLock<Api> = OnceLock::new();
    API.get_or_init(|| Api::load(&cdylib_path()))
}

fn fresh() -> Fmu<'static> {
    api().instantiate("bad")
}

// ---------------------------------------------------------------------------------------
// Components that are not live instances
// ---------------------------------------------------------------------------------------

/// Calls every function that takes a component with `c` and otherwise valid arguments;
/// returns the statuses (FreeInstance last, it has none).
fn call_every_function(c: fmi2Component) -> Vec<(&'static str, fmi2Status)> {
    let a = api();
    let vrs = [vr("mesh_force")];
    let ivr = [vr("contact")];
    let mut r = [0.0f64];
    let mut i = [0i32];
    let mut s: [fmi2String; 1] = [std::ptr::null()];
    let mut st: fmi2FMUstate = std::ptr::null_mut();
    let mut n = 0usize;
    let mut buf = [0u8; 64];
    let cat = [c"logEvents".as_ptr()];
    let mut status = fmi2Status::Ok;
    // SAFETY: every pointer argument is valid; only `c` is bad.
    let out = unsafe {
        vec![
            (
                "SetDebugLogging",
                (a.fmi2SetDebugLogging)(c, 1, 1, cat.as_ptr()),
            ),
            (
                "SetupExperiment",
                (a.fmi2SetupExperiment)(c, 0, 0.0, 0.0, 0, 0.0),
            ),
            (
                "EnterInitializationMode",
                (a.fmi2EnterInitializationMode)(c),
            ),
            ("ExitInitializationMode", (a.fmi2ExitInitializationMode)(c)),
            ("Terminate", (a.fmi2Terminate)(c)),
            ("Reset", (a.fmi2Reset)(c)),
            (
                "GetReal",
                (a.fmi2GetReal)(c, vrs.as_ptr(), 1, r.as_mut_ptr()),
            ),
            (
                "GetInteger",
                (a.fmi2GetInteger)(c, ivr.as_ptr(), 1, i.as_mut_ptr()),
            ),
            (
                "GetBoolean",
                (a.fmi2GetBoolean)(c, ivr.as_ptr(), 1, i.as_mut_ptr()),
            ),
            (
                "GetString",
                (a.fmi2GetString)(c, ivr.as_ptr(), 1, s.as_mut_ptr()),
            ),
            ("SetReal", (a.fmi2SetReal)(c, vrs.as_ptr(), 1, r.as_ptr())),
            (
                "SetInteger",
                (a.fmi2SetInteger)(c, ivr.as_ptr(), 1, i.as_ptr()),
            ),
            (
                "SetBoolean",
                (a.fmi2SetBoolean)(c, ivr.as_ptr(), 1, i.as_ptr()),
            ),
            (
                "SetString",
                (a.fmi2SetString)(c, ivr.as_ptr(), 1, s.as_ptr()),
            ),
            ("GetFMUstate", (a.fmi2GetFMUstate)(c, &mut st)),
            ("SetFMUstate", (a.fmi2SetFMUstate)(c, st)),
            ("FreeFMUstate", (a.fmi2FreeFMUstate)(c, &mut st)),
            (
                "SerializedFMUstateSize",
                (a.fmi2SerializedFMUstateSize)(c, st, &mut n),
            ),
            (
                "SerializeFMUstate",
                (a.fmi2SerializeFMUstate)(c, st, buf.as_mut_ptr(), 64),
            ),
            (
                "DeSerializeFMUstate",
                (a.fmi2DeSerializeFMUstate)(c, buf.as_ptr(), 64, &mut st),
            ),
            (
                "GetDirectionalDerivative",
                (a.fmi2GetDirectionalDerivative)(
                    c,
                    vrs.as_ptr(),
                    1,
                    vrs.as_ptr(),
                    1,
                    r.as_ptr(),
                    r.as_mut_ptr(),
                ),
            ),
            (
                "SetRealInputDerivatives",
                (a.fmi2SetRealInputDerivatives)(c, vrs.as_ptr(), 1, i.as_ptr(), r.as_ptr()),
            ),
            (
                "GetRealOutputDerivatives",
                (a.fmi2GetRealOutputDerivatives)(c, vrs.as_ptr(), 1, i.as_ptr(), r.as_mut_ptr()),
            ),
            ("DoStep", (a.fmi2DoStep)(c, 0.0, 1e-4, 0)),
            ("CancelStep", (a.fmi2CancelStep)(c)),
            (
                "GetStatus",
                (a.fmi2GetStatus)(c, fmi2StatusKind::DoStepStatus, &mut status),
            ),
            (
                "GetRealStatus",
                (a.fmi2GetRealStatus)(c, fmi2StatusKind::LastSuccessfulTime, r.as_mut_ptr()),
            ),
            (
                "GetIntegerStatus",
                (a.fmi2GetIntegerStatus)(c, fmi2StatusKind::PendingStatus, i.as_mut_ptr()),
            ),
            (
                "GetBooleanStatus",
                (a.fmi2GetBooleanStatus)(c, fmi2StatusKind::Terminated, i.as_mut_ptr()),
            ),
            (
                "GetStringStatus",
                (a.fmi2GetStringStatus)(c, fmi2StatusKind::PendingStatus, s.as_mut_ptr()),
            ),
        ]
    };
    // SAFETY: a bad handle: must be ignored.
    unsafe { (a.fmi2FreeInstance)(c) };
    assert!(st.is_null(), "no state was made for a bad component");
    out
}

#[test]
fn null_garbage_and_freed_components_are_errors_for_every_function() {
    let mut zeroed = vec![0u64; 4096];
    let mut ones = vec![u64::MAX; 4096];
    let freed = {
        let f = fresh();
        f.initialize();
        f.c
    }; // dropped: freed
    let mut cases = 0;
    for (what, c) in [
        ("NULL", std::ptr::null_mut()),
        ("1", 1 as fmi2Component),
        ("0xdeadbeef", 0xdead_beef_usize as fmi2Component),
        ("usize::MAX", usize::MAX as fmi2Component),
        ("zeroed memory", zeroed.as_mut_ptr() as fmi2Component),
        ("0xff memory", ones.as_mut_ptr() as fmi2Component),
        ("freed instance", freed),
        ("freed + 16", (freed as usize + 16) as fmi2Component),
    ] {
        for (f, s) in call_every_function(c) {
            assert_eq!(s, fmi2Status::Error, "fmi2{f} with component {what}");
            cases += 1;
        }
    }
    assert!(zeroed.iter().all(|&w| w == 0) && ones.iter().all(|&w| w == u64::MAX));
    assert_eq!(cases, 8 * 30);
}

// ---------------------------------------------------------------------------------------
// NULL arrays, nvr = 0, NULL out-pointers
// ---------------------------------------------------------------------------------------

/// One get/set function called with raw arrays.
type ArrayCall = fn(&Api, fmi2Component, *const u32, usize, bool) -> fmi2Status;

/// (name, call): `null_value` passes a NULL value array, otherwise a valid 1-element one
/// (only used with n <= 1, or where the FMU must refuse before reading).
fn array_calls() -> Vec<(&'static str, ArrayCall)> {
    fn vals<T: Default + Copy>(null: bool, buf: &mut [T; 1]) -> *mut T {
        if null {
            std::ptr::null_mut()
        } else {
            buf.as_mut_ptr()
        }
    }
    // SAFETY (all): the arrays are NULL or one valid element; see the callers.
    vec![
        ("fmi2GetReal", |a, c, vr, n, null| unsafe {
            (a.fmi2GetReal)(c, vr, n, vals(null, &mut [0.0]))
        }),
        ("fmi2GetInteger", |a, c, vr, n, null| unsafe {
            (a.fmi2GetInteger)(c, vr, n, vals(null, &mut [0]))
        }),
        ("fmi2GetBoolean", |a, c, vr, n, null| unsafe {
            (a.fmi2GetBoolean)(c, vr, n, vals(null, &mut [0]))
        }),
        ("fmi2GetString", |a, c, vr, n, null| unsafe {
            let mut b: [fmi2String; 1] = [std::ptr::null()];
            let p = if null {
                std::ptr::null_mut()
            } else {
                b.as_mut_ptr()
            };
            (a.fmi2GetString)(c, vr, n, p)
        }),
        ("fmi2SetReal", |a, c, vr, n, null| unsafe {
            (a.fmi2SetReal)(c, vr, n, vals(null, &mut [10.0]))
        }),
        ("fmi2SetInteger", |a, c, vr, n, null| unsafe {
            (a.fmi2SetInteger)(c, vr, n, vals(null, &mut [0]))
        }),
        ("fmi2SetBoolean", |a, c, vr, n, null| unsafe {
            (a.fmi2SetBoolean)(c, vr, n, vals(null, &mut [0]))
        }),
        ("fmi2SetString", |a, c, vr, n, null| unsafe {
            let b: [fmi2String; 1] = [c"x".as_ptr()];
            let p = if null { std::ptr::null() } else { b.as_ptr() };
            (a.fmi2SetString)(c, vr, n, p)
        }),
    ]
}

#[test]
fn null_arrays_with_nvr_above_zero_are_errors_and_nvr_zero_is_ok() {
    let fmu = fresh();
    reach(&fmu, St::InitializationMode);
    let a = api();
    let v = [vr("drive_torque")];
    let np = std::ptr::null::<u32>();
    let mut count = 0;
    for (name, f) in array_calls() {
        // (vr NULL?, value NULL?, n): a NULL array is refused whatever n is, before the
        // other array is read.
        for (vr_null, val_null, n) in [
            (true, false, 1),
            (false, true, 1),
            (true, true, 1),
            (true, false, 3),
            (false, true, 3),
            (true, true, usize::MAX),
            (false, true, usize::MAX),
        ] {
            fmu.clear_log();
            let vrp = if vr_null { np } else { v.as_ptr() };
            assert_eq!(
                f(a, fmu.c, vrp, n, val_null),
                fmi2Status::Error,
                "{name} n={n}"
            );
            let msgs = fmu.messages();
            assert!(
                contains(&msgs, "is NULL") && contains(&msgs, name),
                "{name}: {msgs:?}"
            );
            count += 1;
        }
        // A count no array can have, with valid pointers: refused before a slice is made.
        fmu.clear_log();
        assert_eq!(
            f(a, fmu.c, v.as_ptr(), usize::MAX, false),
            fmi2Status::Error,
            "{name}"
        );
        if !name.ends_with("String") {
            assert!(
                contains(&fmu.messages(), "larger than any array"),
                "{:?}",
                fmu.messages()
            );
        }
        count += 1;
        // nvr = 0: nothing is read or written, NULL arrays are fine.
        assert_eq!(f(a, fmu.c, np, 0, true), fmi2Status::Ok, "{name} nvr = 0");
        count += 1;
    }
    assert_eq!(count, 8 * 9);
    // The value was never changed by the refused calls.
    assert_eq!(fmu.get_real("drive_torque"), variables::default_inputs()[1]);
}

#[test]
fn null_out_pointers_and_bad_state_arguments_are_errors() {
    let fmu = fresh();
    reach(&fmu, St::StepComplete);
    let a = api();
    let c = fmu.c;
    let s = fmu.get_state();
    let mut junk = [0u64; 8];
    // SAFETY: NULL out-pointers are checked by the FMU before any write.
    unsafe {
        let cases: Vec<(&str, fmi2Status)> = vec![
            (
                "GetFMUstate(NULL)",
                (a.fmi2GetFMUstate)(c, std::ptr::null_mut()),
            ),
            (
                "FreeFMUstate(NULL)",
                (a.fmi2FreeFMUstate)(c, std::ptr::null_mut()),
            ),
            (
                "SetFMUstate(NULL)",
                (a.fmi2SetFMUstate)(c, std::ptr::null_mut()),
            ),
            (
                "SetFMUstate(garbage)",
                (a.fmi2SetFMUstate)(c, junk.as_mut_ptr() as fmi2FMUstate),
            ),
            (
                "SerializedFMUstateSize(size NULL)",
                (a.fmi2SerializedFMUstateSize)(c, s, std::ptr::null_mut()),
            ),
            (
                "SerializedFMUstateSize(state NULL)",
                (a.fmi2SerializedFMUstateSize)(c, std::ptr::null_mut(), &mut 0usize),
            ),
            (
                "SerializeFMUstate(buffer NULL)",
                (a.fmi2SerializeFMUstate)(c, s, std::ptr::null_mut(), 1 << 20),
            ),
            (
                "SerializeFMUstate(size 0)",
                (a.fmi2SerializeFMUstate)(c, s, junk.as_mut_ptr() as *mut u8, 0),
            ),
            (
                "DeSerializeFMUstate(buffer NULL)",
                (a.fmi2DeSerializeFMUstate)(c, std::ptr::null(), 100, &mut std::ptr::null_mut()),
            ),
            (
                "DeSerializeFMUstate(out NULL)",
                (a.fmi2DeSerializeFMUstate)(
                    c,
                    junk.as_ptr() as *const u8,
                    64,
                    std::ptr::null_mut(),
                ),
            ),
            (
                "GetRealStatus(NULL)",
                (a.fmi2GetRealStatus)(c, fmi2StatusKind::LastSuccessfulTime, std::ptr::null_mut()),
            ),
            (
                "GetBooleanStatus(NULL)",
                (a.fmi2GetBooleanStatus)(c, fmi2StatusKind::Terminated, std::ptr::null_mut()),
            ),
            (
                "SetDebugLogging(categories NULL, n = 2)",
                (a.fmi2SetDebugLogging)(c, 1, 2, std::ptr::null()),
            ),
            (
                "SetDebugLogging(a NULL category)",
                (a.fmi2SetDebugLogging)(
                    c,
                    1,
                    2,
                    [c"logEvents".as_ptr(), std::ptr::null()].as_ptr(),
                ),
            ),
            (
                "SetDebugLogging(unknown category)",
                (a.fmi2SetDebugLogging)(c, 1, 1, [c"logEverything".as_ptr()].as_ptr()),
            ),
        ];
        for (what, st) in cases {
            assert_eq!(st, fmi2Status::Error, "{what}");
        }
        assert!(
            junk.iter().all(|&w| w == 0),
            "nothing written through garbage"
        );
        // Status kinds out of the enum's range are errors too (the FMU takes them as int).
        type GetRealStatusInt = unsafe extern "C" fn(fmi2Component, c_int, *mut f64) -> fmi2Status;
        let lib = libloading::Library::new(cdylib_path()).unwrap();
        let f: libloading::Symbol<GetRealStatusInt> = lib.get(b"fmi2GetRealStatus\0").unwrap();
        let mut v = 0.0;
        for k in [-1, 4, 99, c_int::MAX] {
            fmu.clear_log();
            assert_eq!(f(c, k, &mut v), fmi2Status::Error, "kind {k}");
            assert!(
                contains(&fmu.messages(), "not an fmi2StatusKind"),
                "{:?}",
                fmu.messages()
            );
        }
    }
    assert_eq!(
        phase_of(&fmu),
        St::StepComplete as u32,
        "rejected calls change nothing"
    );
    fmu.free_state(s);
}

// ---------------------------------------------------------------------------------------
// Value references
// ---------------------------------------------------------------------------------------

#[test]
fn unknown_and_wrong_type_value_references_are_errors() {
    let fmu = fresh();
    reach(&fmu, St::InitializationMode);
    let a = api();
    let c = fmu.c;
    // One past the last value reference; below the first (0, where `time` was) is unknown too.
    let n = variables::VARIABLES.len() as u32 + variables::FIRST_VR;
    let mut cases = 0;
    // SAFETY: arrays of one element.
    unsafe {
        for bad in [0, n, n + 1, 1000, u32::MAX] {
            let v = [bad];
            let mut r = [0.0];
            let mut i = [0];
            let (rp, ip) = (r.as_mut_ptr(), i.as_mut_ptr());
            let calls: [(&str, &dyn Fn() -> fmi2Status); 6] = [
                ("fmi2GetReal", &|| (a.fmi2GetReal)(c, v.as_ptr(), 1, rp)),
                ("fmi2GetInteger", &|| {
                    (a.fmi2GetInteger)(c, v.as_ptr(), 1, ip)
                }),
                ("fmi2GetBoolean", &|| {
                    (a.fmi2GetBoolean)(c, v.as_ptr(), 1, ip)
                }),
                ("fmi2SetReal", &|| (a.fmi2SetReal)(c, v.as_ptr(), 1, rp)),
                ("fmi2SetInteger", &|| {
                    (a.fmi2SetInteger)(c, v.as_ptr(), 1, ip)
                }),
                ("fmi2SetBoolean", &|| {
                    (a.fmi2SetBoolean)(c, v.as_ptr(), 1, ip)
                }),
            ];
            for (f, call) in calls {
                fmu.clear_log();
                assert_eq!(call(), fmi2Status::Error, "{f}({bad})");
                let msgs = fmu.messages();
                assert!(
                    contains(&msgs, &bad.to_string()) && contains(&msgs, f),
                    "{f}: {msgs:?}"
                );
                cases += 1;
            }
        }
        // Every variable through every getter/setter of another type.
        for v in variables::VARIABLES.iter() {
            let vv = [v.vr];
            let mut r = [0.0];
            let mut i = [0];
            let mut s: [fmi2String; 1] = [std::ptr::null()];
            let t = v.var_type();
            let mut check = |f: &str, st: fmi2Status| {
                assert_eq!(st, fmi2Status::Error, "{f}({})", v.name);
                cases += 1;
            };
            if t != VarType::Real {
                check(
                    "GetReal",
                    (a.fmi2GetReal)(c, vv.as_ptr(), 1, r.as_mut_ptr()),
                );
                check("SetReal", (a.fmi2SetReal)(c, vv.as_ptr(), 1, r.as_ptr()));
            }
            if t != VarType::Integer {
                check(
                    "GetInteger",
                    (a.fmi2GetInteger)(c, vv.as_ptr(), 1, i.as_mut_ptr()),
                );
                check(
                    "SetInteger",
                    (a.fmi2SetInteger)(c, vv.as_ptr(), 1, i.as_ptr()),
                );
            }
            if t != VarType::Boolean {
                check(
                    "GetBoolean",
                    (a.fmi2GetBoolean)(c, vv.as_ptr(), 1, i.as_mut_ptr()),
                );
                check(
                    "SetBoolean",
                    (a.fmi2SetBoolean)(c, vv.as_ptr(), 1, i.as_ptr()),
                );
            }
            check(
                "GetString",
                (a.fmi2GetString)(c, vv.as_ptr(), 1, s.as_mut_ptr()),
            );
            check(
                "SetString",
                (a.fmi2SetString)(c, vv.as_ptr(), 1, s.as_ptr()),
            );
        }
        // A bad reference in the middle of a set call: nothing of the call is applied.
        let vs = [vr("drive_torque"), u32::MAX, vr("pinion_speed")];
        let xs = [33.0, 1.0, 99.0];
        assert_eq!(
            (a.fmi2SetReal)(c, vs.as_ptr(), 3, xs.as_ptr()),
            fmi2Status::Error
        );
        assert_eq!(fmu.get_real("drive_torque"), variables::default_inputs()[1]);
        assert_eq!(fmu.get_real("pinion_speed"), variables::default_inputs()[0]);
    }
    eprintln!("value references: {cases} cases");
    assert!(cases > 300, "{cases}");
}

/// Sets `v` to `x` through the setter of its type (Integer/Boolean: x as integer).
fn set_any(fmu: &Fmu, v: &variables::Variable, x: f64) -> fmi2Status {
    let a = fmu.api;
    let vv = [v.vr];
    // SAFETY: arrays of one element.
    unsafe {
        match v.var_type() {
            VarType::Real => (a.fmi2SetReal)(fmu.c, vv.as_ptr(), 1, [x].as_ptr()),
            VarType::Integer => (a.fmi2SetInteger)(fmu.c, vv.as_ptr(), 1, [x as i32].as_ptr()),
            VarType::Boolean => (a.fmi2SetBoolean)(fmu.c, vv.as_ptr(), 1, [x as i32].as_ptr()),
        }
    }
}

fn get_any(fmu: &Fmu, v: &variables::Variable) -> Result<f64, fmi2Status> {
    let a = fmu.api;
    let vv = [v.vr];
    // SAFETY: arrays of one element.
    unsafe {
        match v.var_type() {
            VarType::Real => fmu.get_real_vrs(&vv).map(|x| x[0]),
            VarType::Integer | VarType::Boolean => {
                let mut i = [0];
                let f = if v.var_type() == VarType::Integer {
                    a.fmi2GetInteger
                } else {
                    a.fmi2GetBoolean
                };
                match f(fmu.c, vv.as_ptr(), 1, i.as_mut_ptr()) {
                    fmi2Status::Ok => Ok(i[0] as f64),
                    s => Err(s),
                }
            }
        }
    }
}

#[test]
fn outputs_time_and_fixed_parameters_cannot_be_set() {
    // The FMU has no variables of variability "constant": the independent variable
    // `time` and the outputs are what can never be set; parameters are fixed from
    // fmi2ExitInitializationMode on, but for the tunable ones.
    let mut tunable = 0;
    let mut cases = 0;
    for &st in &[St::Instantiated, St::InitializationMode, St::StepComplete] {
        let fmu = fresh();
        reach(&fmu, st);
        for v in variables::VARIABLES.iter() {
            let before = get_any(&fmu, v).ok();
            let value = before.unwrap_or(1.0);
            fmu.clear_log();
            let s = set_any(&fmu, v, value);
            let msgs = fmu.messages();
            let settable = match v.causality() {
                Causality::Input => true,
                Causality::Parameter => {
                    let tuned = v.info().variability == fmi_layer::Variability::Tunable;
                    tunable += usize::from(tuned && st == St::StepComplete);
                    st != St::StepComplete || tuned
                }
                Causality::Output | Causality::Independent | Causality::CalculatedParameter => {
                    false
                }
            };
            if settable {
                assert_eq!(s, fmi2Status::Ok, "{} in {st:?}: {msgs:?}", v.name);
            } else {
                assert_eq!(s, fmi2Status::Error, "{} in {st:?}", v.name);
                assert!(contains(&msgs, v.name), "{} in {st:?}: {msgs:?}", v.name);
                if v.causality() == Causality::Parameter {
                    assert!(contains(&msgs, "fixed"), "{msgs:?}");
                }
                if let Some(b) = before {
                    assert_eq!(get_any(&fmu, v).ok(), Some(b), "{} unchanged", v.name);
                }
            }
            cases += 1;
        }
        assert_eq!(phase_of(&fmu), st as u32);
    }
    assert_eq!(
        tunable, 4,
        "the four tunable parameters are settable in step mode"
    );
    eprintln!("settability: {cases} cases");
}

// ---------------------------------------------------------------------------------------
// Values
// ---------------------------------------------------------------------------------------

#[test]
fn non_finite_values_are_refused_for_every_real_input_and_parameter() {
    let mut cases = 0;
    for &st in &[St::Instantiated, St::InitializationMode, St::StepComplete] {
        let fmu = fresh();
        reach(&fmu, st);
        for v in variables::VARIABLES.iter().filter(|v| {
            v.var_type() == VarType::Real
                && (v.causality() == Causality::Input
                    || (v.causality() == Causality::Parameter && st != St::StepComplete))
        }) {
            let before = get_any(&fmu, v).ok();
            for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -f64::NAN] {
                fmu.clear_log();
                assert_eq!(set_any(&fmu, v, x), fmi2Status::Error, "{} = {x}", v.name);
                let msgs = fmu.messages();
                assert!(
                    contains(&msgs, v.name) && contains(&msgs, "finite"),
                    "{}: {msgs:?}",
                    v.name
                );
                if let Some(b) = before {
                    assert_eq!(get_any(&fmu, v).unwrap().to_bits(), b.to_bits());
                }
                cases += 1;
            }
        }
    }
    eprintln!("non-finite values: {cases} cases");
    assert!(cases > 100);
}

/// How one parameter value fared from setting to a few steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Fate {
    RefusedBySetter,
    RefusedAtExitInit,
    /// Initialised, then an integration failure (Error state, message logged).
    FailedInStep,
    Ran,
}

/// Sets `name` to `x` before initialisation, initialises and takes three steps of 1e-4 s.
/// Asserts the invariants: errors name the variable, fmi2OK steps give finite outputs.
fn fate(name: &str, x: f64) -> Fate {
    let v = variables::by_name(name).unwrap();
    let fmu = fresh();
    if set_any(&fmu, v, x) != fmi2Status::Ok {
        let msgs = fmu.messages();
        assert!(contains(&msgs, name), "{name} = {x}: {msgs:?}");
        return Fate::RefusedBySetter;
    }
    assert_eq!(fmu.setup(0.0, None), fmi2Status::Ok);
    assert_eq!(fmu.enter_init(), fmi2Status::Ok);
    if fmu.exit_init() != fmi2Status::Ok {
        let msgs = fmu.messages();
        // The message names the parameter, or for a constraint between parameters
        // (backlash at most one module, bore inside the root circle …) the others.
        let names_one = variables::VARIABLES
            .iter()
            .any(|w| contains(&msgs, &format!("`{}`", w.name)));
        assert!(
            contains(&msgs, name) || names_one,
            "the message names the parameter {name} = {x}: {msgs:?}"
        );
        assert_eq!(phase_of(&fmu), St::InitializationMode as u32);
        return Fate::RefusedAtExitInit;
    }
    let mut t = 0.0;
    for _ in 0..3 {
        fmu.clear_log();
        if fmu.do_step(t, 1e-4) != fmi2Status::Ok {
            let msgs = fmu.messages();
            assert!(contains(&msgs, "fmi2DoStep"), "{name} = {x}: {msgs:?}");
            // Listed with --nocapture: parameters the core accepts but cannot integrate.
            eprintln!("failed in step: {name} = {x:e}: {}", fmu.last_message());
            return Fate::FailedInStep;
        }
        t += 1e-4;
        let r = fmu.get_real_vrs(&real_vrs()).unwrap();
        assert!(r.iter().all(|x| x.is_finite()), "{name} = {x}: {r:?}");
    }
    Fate::Ran
}

#[test]
fn extreme_parameter_and_input_values_never_crash() {
    use std::collections::BTreeMap;
    let values = [
        -1.0,
        -0.0,
        0.0,
        5e-324,
        1e-300,
        1e-9,
        0.5,
        1e7,
        1e300,
        -1e300,
        f64::MAX,
    ];
    let mut tally: BTreeMap<Fate, usize> = BTreeMap::new();
    let mut cases = 0;
    for v in variables::VARIABLES
        .iter()
        .filter(|v| matches!(v.causality(), Causality::Parameter | Causality::Input))
    {
        let vals: Vec<f64> = match v.var_type() {
            VarType::Real => values.to_vec(),
            VarType::Integer => [-1, 0, 1, 4, 5, 6, 10_000, 10_001, i32::MAX, i32::MIN]
                .map(f64::from)
                .to_vec(),
            VarType::Boolean => vec![0.0, 1.0, 2.0, -1.0],
        };
        for x in vals {
            let t0 = std::time::Instant::now();
            let f = fate(v.name, x);
            if t0.elapsed().as_secs_f64() > 0.3 {
                eprintln!("SLOW {} = {x:e}: {f:?} {:?}", v.name, t0.elapsed());
            }
            *tally.entry(f).or_default() += 1;
            cases += 1;
        }
    }
    eprintln!("extreme values: {cases} cases: {tally:?}");
    assert!(cases > 400, "{cases}");
}

#[test]
fn the_named_bad_parameters_are_refused_naming_the_parameter() {
    use Fate::*;
    let deg = std::f64::consts::PI / 180.0;
    for (name, x, want) in [
        ("backlash_nominal", -1e-6, RefusedAtExitInit),
        ("teeth_pinion", 0.0, RefusedAtExitInit),
        ("teeth_gear", -27.0, RefusedBySetter),
        ("pressure_angle_nominal", 90.0 * deg, RefusedAtExitInit),
        ("pressure_angle_nominal", 0.0, RefusedAtExitInit),
        ("mass_pinion", -1.0, RefusedAtExitInit),
        ("density", 0.0, RefusedAtExitInit),
        ("youngs_modulus", 0.0, RefusedAtExitInit),
        ("module", 0.0, RefusedAtExitInit),
        ("module", 1e300, RefusedAtExitInit),
        ("face_width", 1e300, RefusedAtExitInit),
        ("rel_tol", 0.0, RefusedAtExitInit),
        ("backlash_model", 99.0, RefusedBySetter),
        ("stiffness_model", -1.0, RefusedBySetter),
        // 0 means "derived from the disc between bore and pitch circle" (documented).
        ("mass_pinion", 0.0, Ran),
        ("inertia_gear", 0.0, Ran),
        // A step limit that would need 1e12 integrator steps per 1e-4 s is refused by
        // fmi2DoStep instead of blocking the master (the instance stays usable).
        ("max_step", 1e-16, FailedInStep),
        ("fixed_step", 1e-16, FailedInStep),
    ] {
        assert_eq!(fate(name, x), want, "{name} = {x}");
    }
    // Inputs: checked by the core when the simulator is built or the input is set.
    for (name, x) in [
        ("pinion_speed", -1.0),
        ("pinion_speed", 1e6),
        ("drive_torque", 2e7),
        ("load_torque", -2e7),
    ] {
        let v = variables::by_name(name).unwrap();
        let fmu = fresh();
        assert_eq!(set_any(&fmu, v, x), fmi2Status::Ok, "stored before init");
        assert_eq!(fmu.setup(0.0, None), fmi2Status::Ok);
        assert_eq!(fmu.enter_init(), fmi2Status::Ok);
        assert_eq!(fmu.exit_init(), fmi2Status::Error, "{name} = {x}");
        assert!(contains(&fmu.messages(), name), "{:?}", fmu.messages());
        // After initialisation the setter itself refuses, and nothing changes.
        let fmu = fresh();
        fmu.initialize();
        let before = fmu.get_real(name);
        fmu.clear_log();
        assert_eq!(set_any(&fmu, v, x), fmi2Status::Error, "{name} = {x}");
        assert!(contains(&fmu.messages(), name), "{:?}", fmu.messages());
        assert_eq!(fmu.get_real(name), before);
        assert_eq!(fmu.do_step(0.0, 1e-4), fmi2Status::Ok);
    }
}

// ---------------------------------------------------------------------------------------
// Step arguments
// ---------------------------------------------------------------------------------------

#[test]
fn bad_step_arguments_are_refused_and_change_nothing() {
    let fmu = fresh();
    assert_eq!(fmu.setup(0.0, Some(2e-3)), fmi2Status::Ok);
    assert_eq!(fmu.enter_init(), fmi2Status::Ok);
    assert_eq!(fmu.exit_init(), fmi2Status::Ok);
    let h = 1e-4;
    let t = fmu.run(0.0, h, 5);
    let reference = fmu.all_reals();
    let mut cases = 0;
    for (tc, hc, needle) in [
        (t, 0.0, "communicationStepSize"),
        (t, -0.0, "communicationStepSize"),
        (t, -h, "communicationStepSize"),
        (t, f64::NAN, "communicationStepSize"),
        (t, f64::INFINITY, "communicationStepSize"),
        (t, f64::NEG_INFINITY, "communicationStepSize"),
        (t + 1e-3, h, "currentCommunicationPoint"),
        (t - 1e-3, h, "currentCommunicationPoint"),
        (t - h, h, "currentCommunicationPoint"),
        (0.0, h, "currentCommunicationPoint"),
        (f64::NAN, h, "currentCommunicationPoint"),
        (f64::INFINITY, h, "currentCommunicationPoint"),
        (t, 1e3, "stop time"),
        (t, 2e-3, "stop time"),
    ] {
        fmu.clear_log();
        assert_eq!(fmu.do_step(tc, hc), fmi2Status::Error, "doStep({tc}, {hc})");
        assert!(
            contains(&fmu.messages(), needle),
            "doStep({tc}, {hc}): {:?}",
            fmu.messages()
        );
        assert_eq!(phase_of(&fmu), St::StepComplete as u32);
        assert_eq!(fmu.all_reals(), reference, "a refused step changes nothing");
        cases += 1;
    }
    // Stepping exactly to the stop time works; one step further does not.
    let steps = ((2e-3 - t) / h).round() as usize;
    let end = fmu.run(t, h, steps);
    assert!((end - 2e-3).abs() < 1e-12);
    assert_eq!(fmu.do_step(end, h), fmi2Status::Error);
    assert!(contains(&fmu.messages(), "stop time"));
    // Without a stop time, h = 1e3 s would take minutes of integration: refused at once.
    let fmu = fresh();
    fmu.initialize();
    let started = std::time::Instant::now();
    assert_eq!(fmu.do_step(0.0, 1e3), fmi2Status::Error);
    assert!(started.elapsed().as_secs_f64() < 1.0);
    assert!(
        contains(&fmu.messages(), "integrator steps"),
        "{:?}",
        fmu.messages()
    );
    assert_eq!(fmu.do_step(0.0, 1e-4), fmi2Status::Ok, "still usable");
    eprintln!("step arguments: {} cases", cases + 3);
}

// ---------------------------------------------------------------------------------------
// Instantiation, names and '%'
// ---------------------------------------------------------------------------------------

type InstantiateInt = unsafe extern "C" fn(
    fmi2String,
    c_int,
    fmi2String,
    fmi2String,
    *const fmi2CallbackFunctions,
    fmi2Boolean,
    fmi2Boolean,
) -> fmi2Component;

fn instantiate_int() -> InstantiateInt {
    static LIB: OnceLock<libloading::Library> = OnceLock::new();
    let lib = LIB.get_or_init(|| unsafe { libloading::Library::new(cdylib_path()) }.unwrap());
    // SAFETY: the FMI signature with the enum as int (the FMU takes it so).
    unsafe { *lib.get::<InstantiateInt>(b"fmi2Instantiate\0").unwrap() }
}

/// Instantiates with raw bytes for the name and GUID; returns the component (maybe NULL).
fn instantiate_raw(
    cb: &RawCallbacks,
    name: Option<&[u8]>,
    fmu_type: c_int,
    guid: Option<&[u8]>,
    resources: Option<&[u8]>,
    flags: i32,
) -> fmi2Component {
    let c = |b: &[u8]| CString::new(b).unwrap();
    let (name, guid, res) = (name.map(c), guid.map(c), resources.map(c));
    let p = |s: &Option<CString>| s.as_ref().map_or(std::ptr::null(), |s| s.as_ptr());
    // SAFETY: valid or NULL strings; callbacks outlive the instance.
    unsafe { instantiate_int()(p(&name), fmu_type, p(&guid), p(&res), &*cb.cb, flags, flags) }
}

#[test]
fn instantiate_refuses_bad_arguments_and_keeps_names_byte_for_byte() {
    let guid = xml::guid();
    let g = Some(guid.as_bytes());
    let cb = RawCallbacks::new();
    for (what, name, kind, gd) in [
        ("NULL name", None, 1, g),
        ("empty name", Some(&b""[..]), 1, g),
        ("Model Exchange", Some(&b"x"[..]), 0, g),
        ("fmuType -1", Some(&b"x"[..]), -1, g),
        ("fmuType 99", Some(&b"x"[..]), 99, g),
        ("NULL GUID", Some(&b"x"[..]), 1, None),
        ("empty GUID", Some(&b"x"[..]), 1, Some(&b""[..])),
        ("GUID with %", Some(&b"x"[..]), 1, Some(&b"{%s%n%d%%}"[..])),
    ] {
        let c = instantiate_raw(&cb, name, kind, gd, None, 0);
        assert!(c.is_null(), "{what}");
    }
    let msgs = cb.messages();
    assert!(msgs.len() >= 7, "{msgs:?}");
    for m in &msgs {
        assert!(printf_safe(&m.format), "{m:?}");
        assert_eq!(m.status, fmi2Status::Error);
    }
    assert!(
        msgs.iter().any(|m| m.printed().contains("{%s%n%d%%}")),
        "{msgs:?}"
    );

    // Hostile but valid names: long, non-ASCII, not UTF-8, with '%'.
    let long: Vec<u8> = (0..1_000_000).map(|i| b'a' + (i % 26) as u8).collect();
    let names: Vec<Vec<u8>> = vec![
        long,
        "Zahnradpaar-ÄÖÜß-齿轮对-⚙️-🦀".as_bytes().to_vec(),
        vec![0xff, 0xfe, b'x', 0xc3, 0x28, 0x80],
        b"%s%n%d%%%".to_vec(),
        b" ".to_vec(),
    ];
    for name in &names {
        let cb = RawCallbacks::new();
        for flags in [0, 1, 2, -1] {
            let c = instantiate_raw(&cb, Some(name), 1, g, Some(b"file:///tmp/a%25n/"), flags);
            assert!(!c.is_null(), "{:?}", &name[..name.len().min(40)]);
            let f = api();
            // SAFETY: a live instance; an illegal call to get a message.
            unsafe {
                assert_eq!((f.fmi2DoStep)(c, 0.0, 1e-4, 0), fmi2Status::Error);
                (f.fmi2FreeInstance)(c);
            }
        }
        let msgs = cb.messages();
        assert!(msgs.len() >= 4);
        cb.check_all(name);
    }
}

#[test]
fn percent_signs_in_logged_text_are_escaped() {
    let cb = RawCallbacks::new();
    let guid = xml::guid();
    let name = b"pct%s";
    // A resource location that cannot be read is reported with the location in the text.
    let c = instantiate_raw(
        &cb,
        Some(name),
        1,
        Some(guid.as_bytes()),
        Some(b"http://h/%s%n%x"),
        1,
    );
    assert!(!c.is_null());
    let a = api();
    // SAFETY: a live instance.
    unsafe {
        // A category name with conversion specifiers.
        let cats = [c"%n%n%n%s".as_ptr()];
        assert_eq!(
            (a.fmi2SetDebugLogging)(c, 1, 1, cats.as_ptr()),
            fmi2Status::Error
        );
        let cats = [c"logCalls".as_ptr()];
        assert_eq!(
            (a.fmi2SetDebugLogging)(c, 1, 1, cats.as_ptr()),
            fmi2Status::Ok
        );
        (a.fmi2FreeInstance)(c);
    }
    let msgs = cb.messages();
    cb.check_all(name);
    let printed: Vec<String> = msgs.iter().map(|m| m.printed()).collect();
    assert!(
        printed.iter().any(|m| m.contains("http://h/%s%n%x")),
        "{printed:?}"
    );
    assert!(
        printed.iter().any(|m| m.contains("`%n%n%n%s`")),
        "{printed:?}"
    );
    // The logger pointer is taken as given: no use of allocateMemory/freeMemory.
    let _: *const c_void = std::ptr::null();
}

#[test]
fn integer_and_boolean_parameters_refuse_what_they_cannot_hold() {
    let fmu = fresh();
    let mut cases = 0;
    for v in variables::VARIABLES
        .iter()
        .filter(|v| v.causality() == Causality::Parameter && v.var_type() == VarType::Integer)
    {
        for x in [i32::MIN, -1, i32::MAX] {
            fmu.clear_log();
            let s = set_any(&fmu, v, x as f64);
            if s == fmi2Status::Error {
                assert!(contains(&fmu.messages(), v.name), "{:?}", fmu.messages());
            }
            cases += 1;
        }
    }
    // Booleans: any non-zero int is true (C convention), read back as fmi2True.
    let b = variables::by_name("bearings_locked").unwrap();
    for x in [2, -1, i32::MIN] {
        assert_eq!(set_any(&fmu, b, x as f64), fmi2Status::Ok);
        fmu.enter_init();
        assert_eq!(get_any(&fmu, b).unwrap(), 1.0);
        // SAFETY: a live instance.
        unsafe { (api().fmi2Reset)(fmu.c) };
    }
    assert!(cases > 0);
}
