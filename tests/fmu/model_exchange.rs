//! The Model Exchange functions through the real shared library: every function in every
//! state of the Model Exchange state machine (FMI 2.0.4 §3.2.3: allowed → fmi2OK, otherwise
//! fmi2Error with "Illegal call sequence" and nothing changed), Co-Simulation's step refused
//! on a Model Exchange instance, and a state of one interface refused by the other.

use crate::fmu_common::{Api, Fmu, cdylib_path};
use crate::fmu_harness::contains;
use fmi_rs::fmi2::types::*;
use gearpair_fmu::xml;
use std::sync::OnceLock;

fn api() -> &'static Api {
    static API: OnceLock<Api> = OnceLock::new();
    API.get_or_init(|| Api::load(&cdylib_path()))
}

/// The Model Exchange functions, resolved once.
struct Me {
    _lib: libloading::Library,
    enter_event_mode: fmi2EnterEventModeTYPE,
    new_discrete_states: fmi2NewDiscreteStatesTYPE,
    enter_continuous_time_mode: fmi2EnterContinuousTimeModeTYPE,
    completed_integrator_step: fmi2CompletedIntegratorStepTYPE,
    set_time: fmi2SetTimeTYPE,
    set_continuous_states: fmi2SetContinuousStatesTYPE,
    get_derivatives: fmi2GetDerivativesTYPE,
    get_event_indicators: fmi2GetEventIndicatorsTYPE,
    get_continuous_states: fmi2GetContinuousStatesTYPE,
    get_nominals: fmi2GetNominalsOfContinuousStatesTYPE,
}

fn me() -> &'static Me {
    static ME: OnceLock<Me> = OnceLock::new();
    ME.get_or_init(|| {
        // SAFETY: our own FMU binary; the types are the FMI 2.0 signatures.
        unsafe {
            let lib = libloading::Library::new(cdylib_path()).unwrap();
            macro_rules! sym {
                ($name:literal) => {
                    *lib.get(concat!($name, "\0").as_bytes()).unwrap()
                };
            }
            Me {
                enter_event_mode: sym!("fmi2EnterEventMode"),
                new_discrete_states: sym!("fmi2NewDiscreteStates"),
                enter_continuous_time_mode: sym!("fmi2EnterContinuousTimeMode"),
                completed_integrator_step: sym!("fmi2CompletedIntegratorStep"),
                set_time: sym!("fmi2SetTime"),
                set_continuous_states: sym!("fmi2SetContinuousStates"),
                get_derivatives: sym!("fmi2GetDerivatives"),
                get_event_indicators: sym!("fmi2GetEventIndicators"),
                get_continuous_states: sym!("fmi2GetContinuousStates"),
                get_nominals: sym!("fmi2GetNominalsOfContinuousStates"),
                _lib: lib,
            }
        }
    })
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum St {
    Instantiated,
    InitializationMode,
    EventMode,
    ContinuousTimeMode,
    Terminated,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum F {
    EnterEventMode,
    NewDiscreteStates,
    EnterContinuousTimeMode,
    CompletedIntegratorStep,
    SetTime,
    SetContinuousStates,
    GetDerivatives,
    GetEventIndicators,
    GetContinuousStates,
    GetNominals,
}

/// Where each function is allowed (FMI 2.0.4 §3.2.3, the Reference FMUs' masks).
fn allowed(f: F) -> &'static [St] {
    use St::*;
    match f {
        F::EnterEventMode | F::SetTime => &[EventMode, ContinuousTimeMode],
        F::NewDiscreteStates | F::EnterContinuousTimeMode => &[EventMode],
        F::CompletedIntegratorStep | F::SetContinuousStates => &[ContinuousTimeMode],
        F::GetDerivatives | F::GetEventIndicators | F::GetContinuousStates => &[
            InitializationMode,
            EventMode,
            ContinuousTimeMode,
            Terminated,
        ],
        F::GetNominals => &[Instantiated, EventMode, ContinuousTimeMode, Terminated],
    }
}

fn instantiate() -> Fmu<'static> {
    api()
        .try_instantiate("me", fmi2Type::ModelExchange, &xml::guid(), None)
        .unwrap_or_else(|log| panic!("Model Exchange instantiation failed: {log:?}"))
}

fn reach(fmu: &Fmu, st: St) {
    let m = me();
    if st == St::Instantiated {
        return;
    }
    assert_eq!(fmu.setup(0.0, None), fmi2Status::Ok);
    assert_eq!(fmu.enter_init(), fmi2Status::Ok);
    if st == St::InitializationMode {
        return;
    }
    assert_eq!(fmu.exit_init(), fmi2Status::Ok);
    let mut info = fmi2EventInfo::default();
    // SAFETY: our instance and a valid out-pointer.
    unsafe {
        assert_eq!((m.new_discrete_states)(fmu.c, &mut info), fmi2Status::Ok);
        match st {
            St::ContinuousTimeMode => {
                assert_eq!((m.enter_continuous_time_mode)(fmu.c), fmi2Status::Ok)
            }
            St::Terminated => assert_eq!((fmu.api.fmi2Terminate)(fmu.c), fmi2Status::Ok),
            _ => {}
        }
    }
}

fn call(fmu: &Fmu, f: F) -> fmi2Status {
    let m = me();
    let mut x = [0.0; 15];
    let mut z = [0.0; 3];
    let mut info = fmi2EventInfo::default();
    let (mut enter, mut terminate) = (0, 0);
    // SAFETY: arrays of the sizes the model description gives, valid out-pointers.
    unsafe {
        match f {
            F::EnterEventMode => (m.enter_event_mode)(fmu.c),
            F::NewDiscreteStates => (m.new_discrete_states)(fmu.c, &mut info),
            F::EnterContinuousTimeMode => (m.enter_continuous_time_mode)(fmu.c),
            F::CompletedIntegratorStep => {
                (m.completed_integrator_step)(fmu.c, 1, &mut enter, &mut terminate)
            }
            F::SetTime => (m.set_time)(fmu.c, 1e-3),
            F::SetContinuousStates => (m.set_continuous_states)(fmu.c, x.as_ptr(), 15),
            F::GetDerivatives => (m.get_derivatives)(fmu.c, x.as_mut_ptr(), 15),
            F::GetEventIndicators => (m.get_event_indicators)(fmu.c, z.as_mut_ptr(), 3),
            F::GetContinuousStates => (m.get_continuous_states)(fmu.c, x.as_mut_ptr(), 15),
            F::GetNominals => (m.get_nominals)(fmu.c, x.as_mut_ptr(), 15),
        }
    }
}

#[test]
fn every_model_exchange_function_in_every_state() {
    use F::*;
    let functions = [
        EnterEventMode,
        NewDiscreteStates,
        EnterContinuousTimeMode,
        CompletedIntegratorStep,
        SetTime,
        SetContinuousStates,
        GetDerivatives,
        GetEventIndicators,
        GetContinuousStates,
        GetNominals,
    ];
    let states = [
        St::Instantiated,
        St::InitializationMode,
        St::EventMode,
        St::ContinuousTimeMode,
        St::Terminated,
    ];
    for f in functions {
        for st in states {
            let fmu = instantiate();
            reach(&fmu, st);
            fmu.clear_log();
            let status = call(&fmu, f);
            let msgs = fmu.messages();
            if allowed(f).contains(&st) {
                assert_eq!(status, fmi2Status::Ok, "{f:?} in {st:?}: {msgs:?}");
            } else {
                assert_eq!(status, fmi2Status::Error, "{f:?} in {st:?}");
                assert!(
                    contains(&msgs, "Illegal call sequence"),
                    "{f:?} in {st:?}: {msgs:?}"
                );
            }
        }
    }
}

#[test]
fn co_simulation_calls_are_refused_on_a_model_exchange_instance() {
    for st in [St::EventMode, St::ContinuousTimeMode] {
        let fmu = instantiate();
        reach(&fmu, st);
        fmu.clear_log();
        // SAFETY: our instance.
        let s = unsafe { (fmu.api.fmi2DoStep)(fmu.c, 0.0, 1e-4, 1) };
        assert_eq!(s, fmi2Status::Error);
        assert!(contains(
            &fmu.messages(),
            "fmi2DoStep: Illegal call sequence"
        ));
        // The instance goes on.
        assert_eq!(call(&fmu, F::GetDerivatives), fmi2Status::Ok);
    }
}

#[test]
fn an_fmu_state_of_one_interface_is_refused_by_the_other() {
    let me_fmu = instantiate();
    reach(&me_fmu, St::ContinuousTimeMode);
    let cs_fmu = api().instantiate("cs");
    cs_fmu.initialize();
    for (from, into) in [(&me_fmu, &cs_fmu), (&cs_fmu, &me_fmu)] {
        let s = from.get_state();
        let bytes = from.serialize(s);
        from.free_state(s);
        into.clear_log();
        assert!(into.deserialize(&bytes).is_err());
        assert!(
            contains(&into.messages(), "other interface"),
            "{:?}",
            into.messages()
        );
    }
    // Within Model Exchange a state round-trips.
    let s = me_fmu.get_state();
    let bytes = me_fmu.serialize(s);
    me_fmu.free_state(s);
    let restored = me_fmu.deserialize(&bytes).unwrap();
    me_fmu.free_state(restored);
}
