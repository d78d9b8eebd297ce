//! The FMI 2.0 state machines (Co-Simulation and Model Exchange share the states up to
//! the end of initialisation) and the failure of a call.

use crate::types::fmi2Status;

/// States of the FMI 2 state machines, as bits for the masks below. A Co-Simulation
/// instance moves through the `Step*` states after initialisation, a Model Exchange instance
/// between `EventMode` and `ContinuousTimeMode`; the other states are common.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u16)]
pub enum Phase {
    Instantiated = 1,
    InitializationMode = 2,
    StepComplete = 4,
    StepInProgress = 8,
    StepFailed = 16,
    StepCanceled = 32,
    Terminated = 64,
    Error = 128,
    Fatal = 256,
    /// Model Exchange: discrete states may change (`fmi2NewDiscreteStates`).
    EventMode = 512,
    /// Model Exchange: the host integrates the continuous states.
    ContinuousTimeMode = 1024,
}

impl Phase {
    pub(crate) fn code(self) -> u16 {
        self as u16
    }
    pub(crate) fn from_code(c: u16) -> Option<Phase> {
        use Phase::*;
        [
            Instantiated,
            InitializationMode,
            StepComplete,
            StepInProgress,
            StepFailed,
            StepCanceled,
            Terminated,
            Error,
            Fatal,
            EventMode,
            ContinuousTimeMode,
        ]
        .into_iter()
        .find(|p| p.code() == c)
    }
    pub fn allowed(self, mask: u16) -> bool {
        self.code() & mask != 0
    }

    /// A state of the Model Exchange machine after initialisation.
    pub fn is_model_exchange(self) -> bool {
        matches!(self, Phase::EventMode | Phase::ContinuousTimeMode)
    }

    /// A state of the Co-Simulation machine after initialisation.
    pub fn is_co_simulation(self) -> bool {
        matches!(
            self,
            Phase::StepComplete | Phase::StepInProgress | Phase::StepFailed | Phase::StepCanceled
        )
    }
}

/// Which functions may be called in which state (FMI 2.0.4, sections 3.2.3 and 4.2.4; the
/// same masks as the Modelica Association's Reference FMUs). An instance of one interface
/// never enters the other's states, so one mask serves both where the standard allows a
/// function in both.
pub mod mask {
    use super::Phase::*;
    const fn m(p: super::Phase) -> u16 {
        p as u16
    }
    pub const ANY: u16 = m(Instantiated)
        | m(InitializationMode)
        | m(StepComplete)
        | m(StepInProgress)
        | m(StepFailed)
        | m(StepCanceled)
        | m(Terminated)
        | m(Error)
        | m(EventMode)
        | m(ContinuousTimeMode);
    pub const SET_DEBUG_LOGGING: u16 = ANY;
    /// Also FreeInstance, Reset and the FMU-state functions.
    pub const NOT_IN_PROGRESS: u16 = m(Instantiated)
        | m(InitializationMode)
        | m(StepComplete)
        | m(StepFailed)
        | m(StepCanceled)
        | m(Terminated)
        | m(Error)
        | m(EventMode)
        | m(ContinuousTimeMode);
    pub const SETUP_EXPERIMENT: u16 = m(Instantiated);
    pub const ENTER_INITIALIZATION_MODE: u16 = m(Instantiated);
    pub const EXIT_INITIALIZATION_MODE: u16 = m(InitializationMode);
    pub const TERMINATE: u16 =
        m(StepComplete) | m(StepFailed) | m(EventMode) | m(ContinuousTimeMode);
    pub const GET: u16 = m(InitializationMode)
        | m(StepComplete)
        | m(StepFailed)
        | m(StepCanceled)
        | m(Terminated)
        | m(Error)
        | m(EventMode)
        | m(ContinuousTimeMode);
    /// In continuous-time mode only inputs may be set (the fixed parameters are refused by
    /// the instance's own check).
    pub const SET: u16 = m(Instantiated)
        | m(InitializationMode)
        | m(StepComplete)
        | m(EventMode)
        | m(ContinuousTimeMode);
    pub const SET_REAL_INPUT_DERIVATIVES: u16 =
        m(Instantiated) | m(InitializationMode) | m(StepComplete);
    pub const GET_REAL_OUTPUT_DERIVATIVES: u16 =
        m(StepComplete) | m(StepFailed) | m(StepCanceled) | m(Terminated) | m(Error);
    pub const DO_STEP: u16 = m(StepComplete);
    pub const CANCEL_STEP: u16 = m(StepInProgress);
    pub const GET_STATUS: u16 = m(StepComplete) | m(StepInProgress) | m(StepFailed) | m(Terminated);

    // Model Exchange (FMI 2.0.4, section 3.2.3).
    pub const ENTER_EVENT_MODE: u16 = m(EventMode) | m(ContinuousTimeMode);
    pub const NEW_DISCRETE_STATES: u16 = m(EventMode);
    pub const ENTER_CONTINUOUS_TIME_MODE: u16 = m(EventMode);
    pub const COMPLETED_INTEGRATOR_STEP: u16 = m(ContinuousTimeMode);
    pub const SET_TIME: u16 = m(EventMode) | m(ContinuousTimeMode);
    pub const SET_CONTINUOUS_STATES: u16 = m(ContinuousTimeMode);
    pub const GET_EVENT_INDICATORS: u16 =
        m(InitializationMode) | m(EventMode) | m(ContinuousTimeMode) | m(Terminated) | m(Error);
    pub const GET_CONTINUOUS_STATES: u16 = GET_EVENT_INDICATORS;
    pub const GET_DERIVATIVES: u16 = GET_EVENT_INDICATORS;
    pub const GET_NOMINALS: u16 =
        m(Instantiated) | m(EventMode) | m(ContinuousTimeMode) | m(Terminated) | m(Error);
}

/// A failed call: the message to log, and whether the instance must enter the Error state
/// (the model could not proceed) or stays where it was (the call was rejected before
/// anything changed).
#[derive(Debug)]
pub struct Failure {
    pub msg: String,
    pub enter_error_state: bool,
}

impl Failure {
    pub fn rejected(msg: impl Into<String>) -> Failure {
        Failure {
            msg: msg.into(),
            enter_error_state: false,
        }
    }
    pub fn model(msg: impl Into<String>) -> Failure {
        Failure {
            msg: msg.into(),
            enter_error_state: true,
        }
    }
}

pub(crate) type Res = Result<fmi2Status, Failure>;
