//! The FMI 2.0 Co-Simulation state machine and the failure of a call.

use crate::types::fmi2Status;

/// States of the FMI 2 Co-Simulation state machine, as bits for the masks below.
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
        ]
        .into_iter()
        .find(|p| p.code() == c)
    }
    pub fn allowed(self, mask: u16) -> bool {
        self.code() & mask != 0
    }
}

/// Which functions may be called in which state (FMI 2.0.4, section 4.2.4; the same masks
/// as the Modelica Association's Reference FMUs).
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
        | m(Error);
    pub const SET_DEBUG_LOGGING: u16 = ANY;
    /// Also FreeInstance, Reset and the FMU-state functions.
    pub const NOT_IN_PROGRESS: u16 = m(Instantiated)
        | m(InitializationMode)
        | m(StepComplete)
        | m(StepFailed)
        | m(StepCanceled)
        | m(Terminated)
        | m(Error);
    pub const SETUP_EXPERIMENT: u16 = m(Instantiated);
    pub const ENTER_INITIALIZATION_MODE: u16 = m(Instantiated);
    pub const EXIT_INITIALIZATION_MODE: u16 = m(InitializationMode);
    pub const TERMINATE: u16 = m(StepComplete) | m(StepFailed);
    pub const GET: u16 = m(InitializationMode)
        | m(StepComplete)
        | m(StepFailed)
        | m(StepCanceled)
        | m(Terminated)
        | m(Error);
    pub const SET: u16 = m(Instantiated) | m(InitializationMode) | m(StepComplete);
    pub const SET_REAL_INPUT_DERIVATIVES: u16 =
        m(Instantiated) | m(InitializationMode) | m(StepComplete);
    pub const GET_REAL_OUTPUT_DERIVATIVES: u16 =
        m(StepComplete) | m(StepFailed) | m(StepCanceled) | m(Terminated) | m(Error);
    pub const DO_STEP: u16 = m(StepComplete);
    pub const CANCEL_STEP: u16 = m(StepInProgress);
    pub const GET_STATUS: u16 = m(StepComplete) | m(StepInProgress) | m(StepFailed) | m(Terminated);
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
