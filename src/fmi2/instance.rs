//! One FMU instance in safe Rust: the state machine, get/set through the variable table,
//! stepping, FMU states and their byte layout. `exports.rs` only converts the C arguments
//! and calls these methods inside `catch_unwind`.

use super::codec::{self, Reader, Writer};
use super::variables::{self, Binding, Input, VarType, Variable};
use super::xml::LOG_CATEGORIES;
use crate::params::{Compact, ParamError, Params};
use crate::simulator::{InputError, Outputs, Simulator};
use fmi_rs::fmi2::types::{fmi2ComponentEnvironment, fmi2Status, fmi2String};
use std::collections::HashMap;
use std::ffi::{CString, c_void};
use std::path::PathBuf;

/// The FMI logger. It is C-variadic in the standard; it is only ever called with a
/// message that has no conversion specifiers left (every `%` escaped), so no variadic
/// arguments are passed.
pub type LoggerFn = unsafe extern "C" fn(
    fmi2ComponentEnvironment,
    fmi2String,
    fmi2Status,
    fmi2String,
    fmi2String,
    ...
);

/// Layout of `fmi2CallbackFunctions` with every function pointer nullable, so that a NULL
/// logger can be detected before it is called (`fmi_rs` types the logger as a
/// non-nullable fn pointer, and reading NULL into such a type is undefined behaviour).
#[repr(C)]
pub struct Callbacks {
    pub logger: Option<LoggerFn>,
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    pub step_finished: Option<unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2Status)>,
    pub component_environment: fmi2ComponentEnvironment,
}

// The mirror must have exactly the layout of the fmi-rs struct it reinterprets.
const _: () = {
    use fmi_rs::fmi2::types::fmi2CallbackFunctions as F;
    assert!(std::mem::size_of::<Callbacks>() == std::mem::size_of::<F>());
    assert!(std::mem::align_of::<Callbacks>() == std::mem::align_of::<F>());
};

/// Where log messages go.
pub enum Sink {
    C {
        logger: LoggerFn,
        env: fmi2ComponentEnvironment,
    },
    /// Collected in memory (unit tests of the state machine, no C involved).
    #[cfg(test)]
    Memory(Vec<(fmi2Status, String, String)>),
}

/// Turns a message into a printf format string that prints it literally, without
/// interior NULs (which would cut it short).
pub fn printf_escape(msg: &str) -> CString {
    let s = msg.replace('%', "%%").replace('\0', "\\0");
    // Cannot fail: NULs were replaced.
    CString::new(s).unwrap_or_default()
}

thread_local! {
    /// How many calls into a master's logger are running on this thread: more than 0 while
    /// a logger callback runs, 2 when that callback called back into the FMU and the FMU
    /// logs again. Const-initialised and without a destructor, so that it registers no
    /// thread-exit hook that would keep the library from being unloaded.
    static LOGGER_DEPTH: std::cell::Cell<u32> = const { std::cell::Cell::new(0) };
}

/// The number of logger calls running on this thread (see `LOGGER_DEPTH`).
pub fn logger_depth() -> u32 {
    LOGGER_DEPTH.with(|d| d.get())
}

/// Calls a C logger.
///
/// # Safety
/// `logger` must be a valid FMI logger for `env`.
pub unsafe fn log_to_c(
    logger: LoggerFn,
    env: fmi2ComponentEnvironment,
    instance_name: &CString,
    status: fmi2Status,
    category: &str,
    msg: &str,
) {
    let category = printf_escape(category);
    let msg = printf_escape(msg);
    // A C logger cannot unwind into Rust (extern "C"), so the count is always restored.
    LOGGER_DEPTH.with(|d| d.set(d.get().saturating_add(1)));
    // SAFETY: the strings live until the call returns; the caller vouches for the logger.
    unsafe {
        logger(
            env,
            instance_name.as_ptr(),
            status,
            category.as_ptr(),
            msg.as_ptr(),
        )
    };
    LOGGER_DEPTH.with(|d| d.set(d.get().saturating_sub(1)));
}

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
    fn code(self) -> u16 {
        self as u16
    }
    fn from_code(c: u16) -> Option<Phase> {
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

pub type Res = Result<fmi2Status, Failure>;

#[derive(Debug, Clone, Copy)]
pub struct LogFlags {
    pub events: bool,
    pub warning: bool,
    pub error: bool,
    pub calls: bool,
}

impl LogFlags {
    /// Errors and warnings are reported even with debug logging off: a master that gets
    /// fmi2Error needs the reason. `fmi2SetDebugLogging` can still switch them off.
    /// `logCalls` stays off until asked for by name (or by nCategories = 0): libcosim
    /// instantiates with loggingOn = true and reads every variable every step, which would
    /// otherwise log several lines per step.
    fn new(logging_on: bool) -> LogFlags {
        LogFlags {
            events: logging_on,
            warning: true,
            error: true,
            calls: false,
        }
    }
    fn get_mut(&mut self, category: &str) -> Option<&mut bool> {
        match category {
            "logEvents" => Some(&mut self.events),
            "logStatusWarning" => Some(&mut self.warning),
            "logStatusError" => Some(&mut self.error),
            "logCalls" => Some(&mut self.calls),
            _ => None,
        }
    }
    fn enabled(&self, category: &str) -> bool {
        match category {
            "logEvents" => self.events,
            "logStatusWarning" => self.warning,
            "logStatusError" => self.error,
            "logCalls" => self.calls,
            _ => true,
        }
    }
}

/// Everything that `fmi2Reset` puts back and an FMU state holds.
#[derive(Clone)]
pub struct Core {
    params: Params,
    /// speed_in, torque_in, torque_load.
    inputs: [f64; 3],
    start_time: f64,
    stop_time: Option<f64>,
    /// The master's time: the last communication point reached.
    time: f64,
    /// Built when initialisation mode needs outputs or ends; fixed afterwards.
    sim: Option<Simulator>,
    /// Parameters or inputs changed since `sim` was built (initialisation only).
    sim_stale: bool,
    /// Outputs at `time`, computed on the first get after a change.
    outputs: Option<Outputs>,
    /// Average integrator step of the last fmi2DoStep [s] (0 = unknown): decides whether
    /// a step is integrated in one go or in chunks with a work limit. A heuristic only:
    /// chunking does not change the trajectory, so it is not part of the FMU state.
    step_estimate: f64,
}

impl Core {
    fn new() -> Core {
        Core {
            params: Params::default(),
            inputs: variables::default_inputs(),
            start_time: 0.0,
            stop_time: None,
            time: 0.0,
            sim: None,
            sim_stale: true,
            outputs: None,
            step_estimate: 0.0,
        }
    }
}

/// An FMU state (`fmi2FMUstate`): a full copy of the instance's [`Core`] and phase.
pub struct Snapshot {
    phase: Phase,
    core: Core,
    /// The serialised bytes, kept between `fmi2SerializedFMUstateSize` and
    /// `fmi2SerializeFMUstate` so that the state is encoded once.
    serialized: Option<Vec<u8>>,
}

impl Snapshot {
    /// The serialised bytes (computed once and kept).
    pub fn serialized(&mut self) -> &[u8] {
        let (phase, core) = (self.phase, &self.core);
        self.serialized
            .get_or_insert_with(|| serialize(phase, core))
    }
}

pub struct Instance {
    pub name: CString,
    sink: Sink,
    pub log: LogFlags,
    pub resource_dir: Option<PathBuf>,
    pub phase: Phase,
    core: Core,
    /// The FMU states this instance handed out, by handle (see `registry`). They are
    /// freed with the instance: fmi2FreeInstance frees everything the instance allocated.
    states: HashMap<usize, Snapshot>,
}

// SAFETY: the only non-Send part is the master's `componentEnvironment` pointer in the
// sink, which the FMU never dereferences: it only passes it back to the master's logger.
// FMI 2.0 lets a master call an instance from any thread (one call at a time, which the
// registry's per-instance mutex enforces).
unsafe impl Send for Sink {}

// Masters call one instance from several threads (one at a time): everything it owns must
// be Send. Raw pointers in `Sink` belong to the master and are only passed back to it.
const _: fn() = || {
    fn is_send<T: Send>() {}
    is_send::<Simulator>();
    is_send::<Params>();
    is_send::<Instance>();
};

/// Message for a parameter error, in FMU names (the core names its own fields).
pub fn describe_param_error(e: &ParamError) -> String {
    match e {
        ParamError::OutOfRange {
            field,
            value,
            allowed,
        } => {
            let name = variables::fmu_name_of_field(field);
            if name == *field {
                e.to_string()
            } else {
                format!("`{name}` is invalid: the core's `{field}` = {value} must be {allowed}")
            }
        }
        _ => e.to_string(),
    }
}

/// Message for an input the core rejects, in FMU names.
pub fn describe_input_error(e: &InputError) -> String {
    let name = match e.name {
        "speed" => "speed_in",
        "drive_torque" => "torque_in",
        "load_torque" => "torque_load",
        other => other,
    };
    format!(
        "input `{name}` = {} is invalid: {}",
        Compact(e.value),
        e.reason
    )
}

/// " (parameters set away from their start values: `a`, `b`)", or "" if none.
fn changed_parameters(params: &Params) -> String {
    let changed: Vec<String> = codec::differences(&Params::default(), params)
        .into_iter()
        .filter(|f| !variables::INPUT_FIELDS.iter().any(|(i, _)| i == f))
        .map(|f| format!("`{}`", variables::fmu_name_of_field(f)))
        .collect();
    if changed.is_empty() {
        String::new()
    } else {
        format!(
            " (parameters set away from their start values: {})",
            changed.join(", ")
        )
    }
}

/// The first Real output that is NaN or infinite, by FMU name.
fn first_non_finite(o: &Outputs) -> Option<(&'static str, f64)> {
    variables::VARIABLES.iter().find_map(|v| match v.binding {
        Binding::RealOut(get) if !get(o).is_finite() => Some((v.name, get(o))),
        _ => None,
    })
}

/// Builds the simulator from the parameters and the inputs (the inputs set the operating
/// point that the initial equilibrium is computed for).
fn build_simulator(params: &Params, inputs: &[f64; 3]) -> Result<Simulator, String> {
    let mut p = params.clone();
    p.speed_rpm = variables::rad_s_to_rpm(inputs[Input::Speed as usize]);
    p.drive_torque = inputs[Input::DriveTorque as usize];
    p.load_torque = Some(inputs[Input::LoadTorque as usize]);
    let mut sim = Simulator::new(p).map_err(|e| {
        let mut msg = describe_param_error(&e);
        if let ParamError::Inconsistent(_) = e {
            // The core's consistency checks name derived quantities (contact ratio, tooth
            // thickness …), not the parameter that caused them: name the candidates.
            msg.push_str(&changed_parameters(params));
        }
        msg
    })?;
    sim.set_inputs(inputs[0], inputs[1], inputs[2])
        .map_err(|e| describe_input_error(&e))?;
    Ok(sim)
}

fn lookup(vr: u32, want: VarType, func: &str) -> Result<&'static Variable, Failure> {
    let v = variables::by_vr(vr).ok_or_else(|| {
        Failure::rejected(format!("{func}: no variable has value reference {vr}"))
    })?;
    if v.var_type() != want {
        return Err(Failure::rejected(format!(
            "{func}: `{}` (value reference {vr}) is {}, not {}",
            v.name,
            v.var_type().xml_name(),
            want.xml_name()
        )));
    }
    Ok(v)
}

fn fnv1a_64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Serialised FMU state layout, version 2 (little-endian):
///
/// | offset | size | field |
/// | --- | --- | --- |
/// | 0 | 8 | magic `SGPFMU2S` |
/// | 8 | 4 | layout version (2) |
/// | 12 | 4 | flags, 0 |
/// | 16 | 8 | total length in bytes, header included |
/// | 24 | 8 | interface fingerprint: FNV-1a 64 of the GUID of the FMU that wrote it |
/// | 32 | 8 | parameter fingerprint: FNV-1a 64 of the encoded parameters |
/// | 40 | 8 | checksum: FNV-1a 64 of the body (offset 48 to the end) |
/// | 48 | … | body: phase, times, inputs, parameters, simulator (parameters + core state) |
///
/// Version 1 had no interface fingerprint: a state of another build with the same byte
/// layout of `Params` but another meaning could be read as this one's.
pub const STATE_FILE_MAGIC: &[u8; 8] = b"SGPFMU2S";
pub const STATE_LAYOUT_VERSION: u32 = 2;
const HEADER_LEN: usize = 48;

/// FNV-1a 64 of this build's GUID (which is derived from the whole interface: variables,
/// start values, units), computed once.
pub fn interface_fingerprint() -> u64 {
    static FP: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    *FP.get_or_init(|| fnv1a_64(super::xml::guid_cached().as_bytes()))
}

impl Instance {
    pub fn new(name: CString, sink: Sink, logging_on: bool, resource_dir: Option<PathBuf>) -> Self {
        Instance {
            name,
            sink,
            log: LogFlags::new(logging_on),
            resource_dir,
            phase: Phase::Instantiated,
            core: Core::new(),
            states: HashMap::new(),
        }
    }

    pub fn log(&mut self, status: fmi2Status, category: &str, msg: &str) {
        if !self.log.enabled(category) {
            return;
        }
        match &mut self.sink {
            // SAFETY: the logger came from the master's callbacks at instantiation.
            Sink::C { logger, env } => unsafe {
                log_to_c(*logger, *env, &self.name, status, category, msg)
            },
            #[cfg(test)]
            Sink::Memory(v) => v.push((status, category.to_owned(), msg.to_owned())),
        }
    }

    pub fn log_error(&mut self, msg: &str) {
        self.log(fmi2Status::Error, "logStatusError", msg);
    }

    pub fn log_event(&mut self, msg: &str) {
        if self.log.events {
            self.log(fmi2Status::Ok, "logEvents", msg);
        }
    }

    #[cfg(test)]
    pub fn messages(&self) -> Vec<String> {
        match &self.sink {
            Sink::Memory(v) => v.iter().map(|(_, _, m)| m.clone()).collect(),
            Sink::C { .. } => vec![],
        }
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> Res {
        if categories.is_empty() {
            self.log = LogFlags {
                events: on,
                warning: on,
                error: on,
                calls: on,
            };
            return Ok(fmi2Status::Ok);
        }
        // Check every name before changing anything.
        let mut flags = self.log;
        for c in categories {
            let flag = flags.get_mut(c).ok_or_else(|| {
                let known: Vec<&str> = LOG_CATEGORIES.iter().map(|(n, _)| *n).collect();
                Failure::rejected(format!(
                    "fmi2SetDebugLogging: unknown log category `{c}` (known: {})",
                    known.join(", ")
                ))
            })?;
            *flag = on;
        }
        self.log = flags;
        Ok(fmi2Status::Ok)
    }

    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Res {
        if !start.is_finite() {
            return Err(Failure::rejected(format!(
                "fmi2SetupExperiment: startTime = {start} is not finite",
                start = Compact(start)
            )));
        }
        if let Some(stop) = stop
            && !(stop.is_finite() && stop >= start)
        {
            return Err(Failure::rejected(format!(
                "fmi2SetupExperiment: stopTime = {stop} must be finite and >= startTime = {start}",
                stop = Compact(stop),
                start = Compact(start)
            )));
        }
        if let Some(tol) = tolerance {
            // The integrator's tolerances are the parameters rel_tol/abs_tol: a master's
            // default tolerance must not make the FMU differ from the native library.
            self.log_event(&format!(
                "fmi2SetupExperiment: tolerance {tol} ignored; set the parameter rel_tol instead",
                tol = Compact(tol)
            ));
        }
        self.core.start_time = start;
        self.core.time = start;
        self.core.stop_time = stop;
        Ok(fmi2Status::Ok)
    }

    pub fn enter_initialization_mode(&mut self) -> Res {
        self.phase = Phase::InitializationMode;
        Ok(fmi2Status::Ok)
    }

    /// Builds the simulator if parameters or inputs changed since it was last built.
    fn ensure_sim(&mut self, func: &str) -> Result<(), Failure> {
        if self.core.sim.is_some() && !self.core.sim_stale {
            return Ok(());
        }
        if self.phase != Phase::InitializationMode {
            return Err(Failure::rejected(format!(
                "{func}: outputs are available from fmi2EnterInitializationMode on"
            )));
        }
        let sim = build_simulator(&self.core.params, &self.core.inputs)
            .map_err(|m| Failure::rejected(format!("{func}: {m}")))?;
        self.core.sim = Some(sim);
        self.core.sim_stale = false;
        self.core.outputs = None;
        Ok(())
    }

    pub fn exit_initialization_mode(&mut self) -> Res {
        // On failure (a bad parameter) the instance stays in initialisation mode, so the
        // master can correct the value and call again.
        self.ensure_sim("fmi2ExitInitializationMode")?;
        // A start from a non-finite state is refused here, not at the first step.
        self.outputs("fmi2ExitInitializationMode")?;
        self.phase = Phase::StepComplete;
        let t = self.core.time;
        let resources = self
            .resource_dir
            .as_ref()
            .map_or("none".to_owned(), |p| p.display().to_string());
        self.log_event(&format!(
            "initialised at t = {t} s (resources: {resources})",
            t = Compact(t)
        ));
        Ok(fmi2Status::Ok)
    }

    pub fn terminate(&mut self) -> Res {
        self.phase = Phase::Terminated;
        self.log_event("terminated");
        Ok(fmi2Status::Ok)
    }

    pub fn reset(&mut self) -> Res {
        self.core = Core::new();
        self.phase = Phase::Instantiated;
        self.log_event("reset to the instantiated state with start values");
        Ok(fmi2Status::Ok)
    }

    fn outputs(&mut self, func: &str) -> Result<Outputs, Failure> {
        if let Some(o) = self.core.outputs
            && !self.core.sim_stale
        {
            return Ok(o);
        }
        self.ensure_sim(func)?;
        let sim = self
            .core
            .sim
            .as_ref()
            .ok_or_else(|| Failure::rejected(format!("{func}: no simulator")))?;
        let o = sim.outputs();
        // The FMU never answers fmi2OK with a NaN or an infinity: parameters the core
        // accepts can still give a non-finite initial state (e.g. a bearing stiffness of
        // 5e-324 N/m puts the static equilibrium at infinity).
        if let Some((name, x)) = first_non_finite(&o) {
            let msg = format!(
                "{func}: output `{name}` = {x} is not finite at t = {}: the parameters give no finite state{}",
                Compact(self.core.time),
                changed_parameters(&self.core.params)
            );
            // Before initialisation ends the master can still change the parameters;
            // after it, the model cannot go on.
            return Err(if self.before_init() {
                Failure::rejected(msg)
            } else {
                Failure::model(msg)
            });
        }
        self.core.outputs = Some(o);
        Ok(o)
    }

    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Res {
        for (vr, slot) in vrs.iter().zip(out.iter_mut()) {
            let v = lookup(*vr, VarType::Real, "fmi2GetReal")?;
            *slot = match v.binding {
                Binding::Input(i) => self.core.inputs[i as usize],
                Binding::RealParam(get, _) => get(&self.core.params),
                Binding::RealOut(get) => get(&self.outputs("fmi2GetReal")?),
                _ => unreachable_type(v)?,
            };
        }
        Ok(fmi2Status::Ok)
    }

    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Res {
        for (vr, slot) in vrs.iter().zip(out.iter_mut()) {
            let v = lookup(*vr, VarType::Integer, "fmi2GetInteger")?;
            *slot = match v.binding {
                Binding::IntParam(get, _) => get(&self.core.params),
                Binding::IntOut(get) => get(&self.outputs("fmi2GetInteger")?),
                _ => unreachable_type(v)?,
            };
        }
        Ok(fmi2Status::Ok)
    }

    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [i32]) -> Res {
        for (vr, slot) in vrs.iter().zip(out.iter_mut()) {
            let v = lookup(*vr, VarType::Boolean, "fmi2GetBoolean")?;
            *slot = match v.binding {
                Binding::BoolParam(get, _) => get(&self.core.params) as i32,
                _ => unreachable_type(v)?,
            };
        }
        Ok(fmi2Status::Ok)
    }

    fn before_init(&self) -> bool {
        matches!(self.phase, Phase::Instantiated | Phase::InitializationMode)
    }

    fn fixed_after_init(&self, v: &Variable, func: &str) -> Result<(), Failure> {
        if self.before_init() {
            Ok(())
        } else {
            Err(Failure::rejected(format!(
                "{func}: parameter `{}` is fixed: set it before fmi2ExitInitializationMode (or after fmi2Reset)",
                v.name
            )))
        }
    }

    /// Applies new parameters and inputs atomically: either all values of the call are
    /// taken or none.
    fn commit(
        &mut self,
        params: Option<Params>,
        inputs: Option<[f64; 3]>,
        func: &str,
    ) -> Result<(), Failure> {
        if let Some(new) = inputs
            && !self.before_init()
        {
            let sim = self
                .core
                .sim
                .as_mut()
                .ok_or_else(|| Failure::rejected(format!("{func}: no simulator")))?;
            sim.set_inputs(new[0], new[1], new[2])
                .map_err(|e| Failure::rejected(format!("{func}: {}", describe_input_error(&e))))?;
            self.core.outputs = None;
        }
        let changed = params.is_some() || inputs.is_some();
        if let Some(p) = params {
            self.core.params = p;
        }
        if let Some(i) = inputs {
            self.core.inputs = i;
        }
        if changed && self.before_init() {
            self.core.sim_stale = true;
        }
        Ok(())
    }

    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Res {
        const F: &str = "fmi2SetReal";
        let mut params: Option<Params> = None;
        let mut inputs: Option<[f64; 3]> = None;
        for (vr, &x) in vrs.iter().zip(values) {
            let v = lookup(*vr, VarType::Real, F)?;
            match v.binding {
                Binding::Input(i) => {
                    if !x.is_finite() {
                        return Err(Failure::rejected(format!(
                            "{F}: input `{}` = {x} is invalid: must be finite",
                            v.name,
                            x = Compact(x)
                        )));
                    }
                    inputs.get_or_insert(self.core.inputs)[i as usize] = x;
                }
                Binding::RealParam(_, set) => {
                    self.fixed_after_init(v, F)?;
                    if !x.is_finite() {
                        return Err(Failure::rejected(format!(
                            "{F}: parameter `{}` = {x} is invalid: must be finite",
                            v.name,
                            x = Compact(x)
                        )));
                    }
                    set(params.get_or_insert_with(|| self.core.params.clone()), x);
                }
                _ => {
                    return Err(Failure::rejected(format!(
                        "{F}: output `{}` cannot be set",
                        v.name
                    )));
                }
            }
        }
        self.commit(params, inputs, F)?;
        Ok(fmi2Status::Ok)
    }

    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Res {
        const F: &str = "fmi2SetInteger";
        let mut params: Option<Params> = None;
        for (vr, &x) in vrs.iter().zip(values) {
            let v = lookup(*vr, VarType::Integer, F)?;
            match v.binding {
                Binding::IntParam(_, set) => {
                    self.fixed_after_init(v, F)?;
                    set(params.get_or_insert_with(|| self.core.params.clone()), x)
                        .map_err(|m| Failure::rejected(format!("{F}: parameter {m}")))?;
                }
                _ => {
                    return Err(Failure::rejected(format!(
                        "{F}: output `{}` cannot be set",
                        v.name
                    )));
                }
            }
        }
        self.commit(params, None, F)?;
        Ok(fmi2Status::Ok)
    }

    pub fn set_boolean(&mut self, vrs: &[u32], values: &[i32]) -> Res {
        const F: &str = "fmi2SetBoolean";
        let mut params: Option<Params> = None;
        for (vr, &x) in vrs.iter().zip(values) {
            let v = lookup(*vr, VarType::Boolean, F)?;
            if let Binding::BoolParam(_, set) = v.binding {
                self.fixed_after_init(v, F)?;
                set(
                    params.get_or_insert_with(|| self.core.params.clone()),
                    x != 0,
                );
            }
        }
        self.commit(params, None, F)?;
        Ok(fmi2Status::Ok)
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> Res {
        const F: &str = "fmi2DoStep";
        if !(h.is_finite() && h > 0.0) {
            return Err(Failure::rejected(format!(
                "{F}: communicationStepSize = {h} must be finite and > 0",
                h = Compact(h)
            )));
        }
        let now = self.core.time;
        // Masters compute communication points in their own arithmetic (libcosim in
        // integer nanoseconds): accept a relative difference of 1e-9, integrate from the
        // FMU's own time to exactly t + h.
        let tol = 1e-9 * now.abs().max(h);
        if !t.is_finite() || (t - now).abs() > tol {
            return Err(Failure::rejected(format!(
                "{F}: currentCommunicationPoint = {t} is not the FMU's time {now}",
                t = Compact(t),
                now = Compact(now)
            )));
        }
        let target = t + h;
        if let Some(stop) = self.core.stop_time
            && target > stop + 1e-9 * stop.abs().max(h)
        {
            return Err(Failure::rejected(format!(
                "{F}: t + h = {target} is beyond the stop time {stop} set in fmi2SetupExperiment",
                target = Compact(target),
                stop = Compact(stop)
            )));
        }
        if target <= now {
            // t lies below the FMU's time by up to the tolerance and h is shorter than
            // that (h = 1e-15 s at t = now − 5e-12 s): the step ends where the FMU already
            // is. Nothing to integrate, and the time cannot go back (the simulator is at
            // `now`), so it stays; the master's next communication point t + h is within
            // the tolerance of it.
            return Ok(fmi2Status::Ok);
        }
        let sim_target = target - self.core.start_time;
        let sim = self
            .core
            .sim
            .as_mut()
            .ok_or_else(|| Failure::model(format!("{F}: no simulator")))?;
        let needed = min_integrator_steps(sim, h);
        if needed > MAX_STEPS_PER_CALL {
            return Err(Failure::rejected(format!(
                "{F}: communicationStepSize = {h} s needs at least {needed:.3e} integrator steps (largest step {:.3e} s, {:.3e} mesh periods); this FMU takes at most {MAX_STEPS_PER_CALL:.0e} per call, so that one call cannot block the master for minutes: use a smaller communication step (if the largest step is absurdly small, check the parameters)",
                step_bound(sim),
                h / sim.mesh_period(),
                h = Compact(h)
            )));
        }
        let estimate = self.core.step_estimate;
        let largest = step_bound(sim);
        let start_time = self.core.start_time;
        self.core.step_estimate = advance_with_limit(sim, sim_target, estimate).map_err(|e| {
            match e {
                Advance::Failed(e) => Failure::model(format!(
                    "{F}: integration from t = {now} to {target} failed: {e}",
                    now = Compact(now),
                    target = Compact(target)
                )),
                // What happened, in numbers: the steps the integrator actually takes (set by
                // its error control and the step caps), and what they make of this step.
                Advance::TooMuchWork {
                    steps,
                    avg,
                    reached,
                    predicted,
                } => Failure::rejected(format!(
                    "{F}: refused after {steps} integrator steps of {avg:.2e} s on average (largest allowed {largest:.2e} s) up to t = {reached}: at that rate reaching t + h = {target} takes about {predicted:.2e} steps, more than the {MAX_STEPS_PER_CALL:.0e} one call takes at most (so that a call cannot block the master for long); nothing changed: use communication steps up to about {limit:.2e} s",
                    reached = Compact(reached + start_time),
                    target = Compact(target),
                    limit = MAX_STEPS_PER_CALL * avg,
                )),
            }
        })?;
        self.core.time = target;
        // Outputs stay lazy (computing them here cost ~7 % of a step for masters that do
        // not read every step): the core keeps the state finite (a non-finite state is a
        // failed step), and `outputs` checks what is derived from it on the first get.
        self.core.outputs = None;
        Ok(fmi2Status::Ok)
    }

    pub fn time(&self) -> f64 {
        self.core.time
    }

    // --- FMU states (by handle, see `registry`) ---

    fn snapshot(&self) -> Snapshot {
        Snapshot {
            phase: self.phase,
            core: self.core.clone(),
            serialized: None,
        }
    }

    fn state_mut(&mut self, handle: usize, func: &str) -> Result<&mut Snapshot, Failure> {
        self.states.get_mut(&handle).ok_or_else(|| {
            Failure::rejected(format!(
                "{func}: {handle:#x} is not an FMU state of this instance (never made by it, already freed, or from another instance)"
            ))
        })
    }

    /// fmi2GetFMUstate: a new state, or `previous` overwritten in place (reusing its
    /// allocation, as the standard allows when the master passes a state back).
    pub fn get_fmu_state(&mut self, previous: Option<usize>, func: &str) -> Result<usize, Failure> {
        match previous {
            None => {
                let h = super::registry::new_handle();
                let s = self.snapshot();
                self.states.insert(h, s);
                Ok(h)
            }
            Some(h) => {
                let s = self.states.get_mut(&h).ok_or_else(|| {
                    Failure::rejected(format!(
                        "{func}: *FMUstate = {h:#x} is not NULL and not an FMU state of this instance"
                    ))
                })?;
                s.phase = self.phase;
                s.core.clone_from(&self.core);
                s.serialized = None;
                Ok(h)
            }
        }
    }

    pub fn set_fmu_state(&mut self, handle: usize, func: &str) -> Res {
        let s = self.states.get(&handle).ok_or_else(|| {
            Failure::rejected(format!(
                "{func}: {handle:#x} is not an FMU state of this instance (never made by it, already freed, or from another instance)"
            ))
        })?;
        self.phase = s.phase;
        self.core.clone_from(&s.core);
        self.log_event(&format!(
            "FMU state restored (t = {} s)",
            Compact(self.core.time)
        ));
        Ok(fmi2Status::Ok)
    }

    pub fn free_fmu_state(&mut self, handle: usize, func: &str) -> Res {
        self.states.remove(&handle).ok_or_else(|| {
            Failure::rejected(format!(
                "{func}: {handle:#x} is not an FMU state of this instance (freed twice, or from another instance)"
            ))
        })?;
        Ok(fmi2Status::Ok)
    }

    /// The serialised bytes of the state behind `handle`.
    pub fn serialized_state(&mut self, handle: usize, func: &str) -> Result<&[u8], Failure> {
        Ok(self.state_mut(handle, func)?.serialized())
    }

    /// fmi2DeSerializeFMUstate: a new state, or `previous` overwritten.
    pub fn deserialize_fmu_state(
        &mut self,
        bytes: &[u8],
        previous: Option<usize>,
        func: &str,
    ) -> Result<usize, Failure> {
        if let Some(h) = previous {
            // Check before decoding: a bad slot must not cost a decode, and nothing
            // changes on error.
            self.state_mut(h, func)?;
        }
        let new = self
            .deserialize(bytes)
            .map_err(|e| Failure::rejected(format!("{func}: {e}")))?;
        let h = previous.unwrap_or_else(super::registry::new_handle);
        self.states.insert(h, new);
        Ok(h)
    }

    fn params_fixed(&self) -> bool {
        !self.before_init()
    }

    pub fn deserialize(&self, bytes: &[u8]) -> Result<Snapshot, String> {
        let (phase, core) = deserialize(bytes, self.core.sim.as_ref())?;
        // A state carries its parameters. Before initialisation they are taken like
        // any parameter value (this is how a state file starts a fresh instance). Once
        // the instance is initialised its parameters are fixed: a state with others
        // would silently turn it into another gear pair, so it is refused.
        if self.params_fixed() && core.params != self.core.params {
            let what = codec::first_difference(&self.core.params, &core.params)
                .map_or(String::new(), |f| {
                    format!(" (`{}` differs)", variables::fmu_name_of_field(f))
                });
            return Err(format!(
                "serialised state was made with other parameters{what}; this instance's parameters are fixed since fmi2ExitInitializationMode: call fmi2Reset first, or deserialise into an instance with the same parameters"
            ));
        }
        Ok(Snapshot {
            phase,
            core,
            serialized: None,
        })
    }
}

/// At most this many integrator steps in one fmi2DoStep: ≈ 0.5–0.8 s in a release build on
/// the project machine (a debug build is ~10 times slower). Two checks enforce it: the
/// a-priori bound [`min_integrator_steps`], from the largest step (≈ 6.1e-5 s at the
/// defaults, the single-contact zone's cap; it refuses h > ≈ 56 s at 1500 rpm at once), and
/// the prediction in [`advance_with_limit`] from the steps actually taken, which is the one
/// that binds: at the defaults the error control and the double-contact zone's smaller cap
/// keep the steps at ≈ 2.9e-5 s on average, so communication steps up to ≈ 28 s pass
/// (test `the_work_limit_is_where_the_documentation_says` in tests/fmu_audit.rs).
const MAX_STEPS_PER_CALL: f64 = 1e6;

/// The integrator's largest step: `fixed_step`, or `max_step` (given, or derived by the
/// core from the highest natural frequency).
fn step_bound(sim: &Simulator) -> f64 {
    let o = sim.solver_options();
    if o.fixed_step > 0.0 {
        o.fixed_step
    } else {
        o.max_step
    }
}

/// A lower bound on the integrator steps over `h`: steps of at most [`step_bound`], plus
/// a step ending at each of the two contact-zone changes per mesh period.
fn min_integrator_steps(sim: &Simulator, h: f64) -> f64 {
    let zones = 2.0 * h / sim.mesh_period(); // 0 at standstill (infinite period)
    let n = h / step_bound(sim) + if zones.is_finite() { zones } else { 0.0 };
    if n.is_nan() { f64::INFINITY } else { n }
}

/// Integration steps per chunk when a communication step is integrated in chunks.
const STEPS_PER_CHUNK: f64 = 100.0;

enum Advance {
    Failed(crate::simulator::SimError),
    /// The work limit would be exceeded; the simulator is back where it started.
    TooMuchWork {
        steps: u64,
        avg: f64,
        reached: f64,
        /// Integrator steps the whole call would take at the measured rate.
        predicted: f64,
    },
}

/// `sim.advance_to(target)` with at most [`MAX_STEPS_PER_CALL`] integrator steps.
/// Returns the average step size taken (the next call's `estimate`).
///
/// The core's `advance_to` has no work limit, and some accepted parameters (e.g. a mass of
/// 1e-9 kg) make its adaptive step collapse to ~1e-12 s without reaching its underflow
/// threshold: one call would run for minutes. A step that fits in [`STEPS_PER_CHUNK`]
/// steps of the estimated size is integrated in one call, as before. A longer one is
/// integrated in chunks of that many estimated steps; after each chunk the work for the
/// rest is predicted from the measured step size, and when the limit would be exceeded
/// the simulator is restored to its state before the call (chunking leaves the trajectory
/// unchanged, so results are the same bits either way).
fn advance_with_limit(sim: &mut Simulator, target: f64, estimate: f64) -> Result<f64, Advance> {
    let start = sim.time();
    let steps0 = sim.counters().steps;
    let mut est = if estimate > 0.0 {
        estimate
    } else {
        step_bound(sim)
    };
    let average = |sim: &Simulator, from: f64, steps_from: u64| {
        let n = sim.counters().steps.saturating_sub(steps_from);
        if n > 0 {
            (sim.time() - from) / n as f64
        } else {
            f64::NAN
        }
    };
    if target - start <= STEPS_PER_CHUNK * est {
        sim.advance_to(target).map_err(Advance::Failed)?;
        let avg = average(sim, start, steps0);
        return Ok(if avg > 0.0 { avg } else { est });
    }
    let before = sim.clone();
    loop {
        let t = sim.time();
        let end = if target - t <= STEPS_PER_CHUNK * est {
            target
        } else {
            t + STEPS_PER_CHUNK * est
        };
        let steps_before = sim.counters().steps;
        if let Err(e) = sim.advance_to(end) {
            *sim = before;
            return Err(Advance::Failed(e));
        }
        let avg = average(sim, t, steps_before);
        if avg > 0.0 {
            est = avg;
        } else {
            // The chunk ended inside one step: the steps are longer than estimated.
            est *= 2.0;
        }
        if end >= target {
            return Ok(est);
        }
        let done = sim.counters().steps.saturating_sub(steps0);
        let predicted = done as f64 + (target - end) / est;
        if predicted > MAX_STEPS_PER_CALL {
            let reached = sim.time();
            let avg = (reached - start) / done.max(1) as f64;
            *sim = before;
            return Err(Advance::TooMuchWork {
                steps: done,
                avg,
                reached,
                predicted,
            });
        }
    }
}

/// A row whose binding does not match its declared type (cannot happen: the type is
/// derived from the binding); an error rather than a panic all the same.
fn unreachable_type<T>(v: &Variable) -> Result<T, Failure> {
    Err(Failure::rejected(format!(
        "internal: `{}` has no getter of its type",
        v.name
    )))
}

fn serialize(phase: Phase, core: &Core) -> Vec<u8> {
    let mut params = Writer::default();
    codec::encode_params(&core.params, &mut params);
    let mut body = Writer::default();
    body.u32(phase.code() as u32);
    body.f64(core.time);
    body.f64(core.start_time);
    body.u8(core.stop_time.is_some() as u8);
    body.f64(core.stop_time.unwrap_or(0.0));
    for x in core.inputs {
        body.f64(x);
    }
    body.u8(core.sim_stale as u8);
    body.block(&params.buf);
    match &core.sim {
        None => body.u8(0),
        Some(sim) => {
            body.u8(1);
            let mut sp = Writer::default();
            codec::encode_params(sim.params(), &mut sp);
            body.block(&sp.buf);
            body.block(&sim.serialize_state());
        }
    }
    let total = HEADER_LEN + body.buf.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(STATE_FILE_MAGIC);
    out.extend_from_slice(&STATE_LAYOUT_VERSION.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&(total as u64).to_le_bytes());
    out.extend_from_slice(&interface_fingerprint().to_le_bytes());
    out.extend_from_slice(&fnv1a_64(&params.buf).to_le_bytes());
    out.extend_from_slice(&fnv1a_64(&body.buf).to_le_bytes());
    out.extend_from_slice(&body.buf);
    out
}

/// What the FMU itself never writes, checked after decoding: a buffer with a valid checksum
/// can still be hand-made or come from a buggy writer, and must not leave the instance in
/// a state that no call sequence can produce.
#[allow(clippy::too_many_arguments)]
fn check_consistency(
    phase: Phase,
    params: &Params,
    time: f64,
    start_time: f64,
    stop_time: Option<f64>,
    inputs: &[f64; 3],
    sim: Option<&Simulator>,
    sim_stale: bool,
) -> Result<(), String> {
    if !(time.is_finite() && start_time.is_finite() && inputs.iter().all(|x| x.is_finite())) {
        return Err("serialised state holds non-finite times or inputs".into());
    }
    if let Some(stop) = stop_time
        && !(stop.is_finite() && stop >= start_time)
    {
        return Err(format!(
            "serialised state holds stop time {stop} before its start time {start_time}",
            stop = Compact(stop),
            start_time = Compact(start_time)
        ));
    }
    if time < start_time {
        return Err(format!(
            "serialised state holds time {time} before its start time {start_time}",
            time = Compact(time),
            start_time = Compact(start_time)
        ));
    }
    use Phase::*;
    match phase {
        // fmi2DoStep never returns fmi2Pending, and Fatal is never entered.
        StepInProgress | StepCanceled | Fatal => {
            return Err(format!(
                "serialised state is in state {phase:?}, which this FMU never enters"
            ));
        }
        StepComplete | StepFailed | Terminated if sim.is_none() => {
            return Err(format!(
                "serialised state is in state {phase:?} but holds no simulator"
            ));
        }
        // After initialisation the simulator is never rebuilt: a stale one would leave
        // the outputs unreadable.
        StepComplete | StepFailed | Terminated if sim_stale => {
            return Err(format!(
                "serialised state is in state {phase:?} but marks its simulator as out of date"
            ));
        }
        _ => {}
    }
    if let Some(sim) = sim {
        // The simulator runs on its own clock from 0 at the start time.
        if sim.time() != time - start_time {
            return Err(format!(
                "serialised state: simulator time {} does not match time {time} - start time {start_time}",
                Compact(sim.time()),
                time = Compact(time),
                start_time = Compact(start_time)
            ));
        }
        if !sim_stale {
            let i = sim.inputs();
            if [i.speed, i.drive_torque, i.load_torque] != *inputs {
                return Err(
                    "serialised state: the simulator's inputs differ from the FMU's".into(),
                );
            }
            // The simulator was built from these parameters; the operating point fields
            // come from the inputs at that time and may have changed since.
            let mut built = sim.params().clone();
            built.speed_rpm = params.speed_rpm;
            built.drive_torque = params.drive_torque;
            built.load_torque = params.load_torque;
            if &built != params {
                return Err(
                    "serialised state: the simulator's parameters differ from the FMU's".into(),
                );
            }
        }
    }
    Ok(())
}

/// Parses and checks a serialised state. `reuse` is the instance's current simulator: when
/// its parameters match, it is cloned instead of rebuilt (building evaluates the stiffness
/// curve).
fn deserialize(bytes: &[u8], reuse: Option<&Simulator>) -> Result<(Phase, Core), String> {
    if bytes.len() < HEADER_LEN {
        return Err(format!(
            "serialised state is {} bytes, shorter than its {HEADER_LEN}-byte header",
            bytes.len()
        ));
    }
    let mut h = Reader::new(&bytes[..HEADER_LEN]);
    let mut magic = [0u8; 8];
    for m in &mut magic {
        *m = h.u8()?;
    }
    if &magic != STATE_FILE_MAGIC {
        return Err("not a SpurGearPair FMU state (bad magic number)".into());
    }
    let version = h.u32()?;
    if version != STATE_LAYOUT_VERSION {
        return Err(format!(
            "serialised state has layout version {version}; this FMU reads version {STATE_LAYOUT_VERSION}"
        ));
    }
    let reserved = h.u32()?;
    if reserved != 0 {
        return Err(format!("serialised state has unknown flags {reserved:#x}"));
    }
    let total = h.u64()?;
    let interface = h.u64()?;
    let fingerprint = h.u64()?;
    let checksum = h.u64()?;
    if interface != interface_fingerprint() {
        return Err(format!(
            "serialised state comes from another build of the FMU (interface fingerprint {interface:#018x}, this build {:#018x}): its variables or start values differ",
            interface_fingerprint()
        ));
    }
    if total < HEADER_LEN as u64 || total > bytes.len() as u64 {
        return Err(format!(
            "serialised state is truncated: header says {total} bytes, buffer has {}",
            bytes.len()
        ));
    }
    // Bytes after `total` (a larger buffer than needed) are not part of the state.
    let body = &bytes[HEADER_LEN..total as usize];
    if fnv1a_64(body) != checksum {
        return Err("serialised state is corrupted (checksum mismatch)".into());
    }
    let mut r = Reader::new(body);
    let phase_code = r.u32()?;
    let phase = u16::try_from(phase_code)
        .ok()
        .and_then(Phase::from_code)
        .ok_or_else(|| format!("invalid phase {phase_code}"))?;
    let time = r.f64()?;
    let start_time = r.f64()?;
    let has_stop = r.bool()?;
    let stop = r.f64()?;
    let mut inputs = [0.0; 3];
    for x in &mut inputs {
        *x = r.f64()?;
    }
    let sim_stale = r.bool()?;
    let params_block = r.block()?;
    if fnv1a_64(params_block) != fingerprint {
        return Err("serialised state: parameter fingerprint mismatch".into());
    }
    let mut pr = Reader::new(params_block);
    let params = codec::decode_params(&mut pr)?;
    pr.finish()?;
    let sim = if r.bool()? {
        let mut spr = Reader::new(r.block()?);
        let sim_params = codec::decode_params(&mut spr)?;
        spr.finish()?;
        let state = r.block()?;
        let mut sim = match reuse {
            Some(s) if s.params() == &sim_params => s.clone(),
            _ => Simulator::new(sim_params)
                .map_err(|e| format!("serialised state holds invalid parameters: {e}"))?,
        };
        sim.restore_state(state)
            .map_err(|e| format!("cannot restore the simulator: {e}"))?;
        Some(sim)
    } else {
        None
    };
    r.finish()?;
    check_consistency(
        phase,
        &params,
        time,
        start_time,
        has_stop.then_some(stop),
        &inputs,
        sim.as_ref(),
        sim_stale,
    )?;
    Ok((
        phase,
        Core {
            params,
            inputs,
            start_time,
            stop_time: has_stop.then_some(stop),
            time,
            sim,
            sim_stale,
            outputs: None,
            step_estimate: 0.0,
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn instance() -> Instance {
        Instance::new(c"test".into(), Sink::Memory(vec![]), false, None)
    }

    fn vr(name: &str) -> u32 {
        variables::by_name(name).unwrap().vr
    }

    #[test]
    fn setters_are_atomic_and_check_values() {
        let mut i = instance();
        let before = i.core.params.clone();
        // A valid parameter together with a NaN input: nothing changes.
        let err = i
            .set_real(&[vr("module"), vr("torque_in")], &[3e-3, f64::NAN])
            .unwrap_err();
        assert!(err.msg.contains("torque_in"), "{}", err.msg);
        assert_eq!(i.core.params, before);
        assert_eq!(i.core.inputs, variables::default_inputs());

        i.set_real(&[vr("module"), vr("torque_in")], &[3e-3, 12.0])
            .unwrap();
        assert_eq!(i.core.params.module, 3e-3);
        assert_eq!(i.core.inputs[1], 12.0);

        let err = i.set_real(&[vr("mesh_force")], &[1.0]).unwrap_err();
        assert!(err.msg.contains("mesh_force"));
        let err = i.set_real(&[9999], &[1.0]).unwrap_err();
        assert!(err.msg.contains("9999"));
        let err = i.set_integer(&[vr("module")], &[1]).unwrap_err();
        assert!(err.msg.contains("not Integer"), "{}", err.msg);
        let err = i.set_integer(&[vr("backlash_model")], &[7]).unwrap_err();
        assert!(err.msg.contains("backlash_model"), "{}", err.msg);
        i.set_boolean(&[vr("bearings_locked")], &[1]).unwrap();
        assert!(i.core.params.bearings_locked);
    }

    #[test]
    fn pressure_angle_is_exposed_in_radians() {
        let mut i = instance();
        i.set_real(&[vr("pressure_angle_nominal")], &[25f64.to_radians()])
            .unwrap();
        assert!((i.core.params.pressure_angle_deg - 25.0).abs() < 1e-12);
    }

    #[test]
    fn logging_categories() {
        let on = Instance::new(c"on".into(), Sink::Memory(vec![]), true, None);
        assert!(on.log.events && on.log.error && on.log.warning && !on.log.calls);
        let mut i = instance();
        assert!(!i.log.events && i.log.error);
        i.set_debug_logging(true, &["logEvents".into()]).unwrap();
        assert!(i.log.events && !i.log.calls);
        let err = i
            .set_debug_logging(false, &["logEvents".into(), "nope".into()])
            .unwrap_err();
        assert!(err.msg.contains("nope"));
        assert!(i.log.events, "a rejected call changes nothing");
        i.set_debug_logging(false, &[]).unwrap();
        assert!(!i.log.events && !i.log.error && !i.log.warning && !i.log.calls);
        i.log_error("x");
        assert!(i.messages().is_empty(), "all categories off");
    }

    #[test]
    fn printf_escaping() {
        assert_eq!(
            printf_escape("100% of %s").to_str().unwrap(),
            "100%% of %%s"
        );
        assert_eq!(printf_escape("a\0b").to_str().unwrap(), "a\\0b");
    }

    #[test]
    fn setup_experiment_checks_times() {
        let mut i = instance();
        assert!(i.setup_experiment(None, f64::NAN, None).is_err());
        assert!(i.setup_experiment(None, 1.0, Some(0.5)).is_err());
        i.setup_experiment(Some(1e-6), 0.5, Some(1.0)).unwrap();
        assert_eq!(i.time(), 0.5);
    }

    #[test]
    fn exit_initialization_names_the_bad_parameter() {
        let mut i = instance();
        i.set_real(&[vr("backlash_nominal")], &[-1e-6]).unwrap();
        i.enter_initialization_mode().unwrap();
        let err = i.exit_initialization_mode().unwrap_err();
        assert!(err.msg.contains("backlash_nominal"), "{}", err.msg);
        assert!(!err.enter_error_state);
        assert_eq!(i.phase, Phase::InitializationMode);

        let mut i = instance();
        i.set_real(&[vr("pressure_angle_nominal")], &[1.0]).unwrap();
        i.enter_initialization_mode().unwrap();
        let err = i.exit_initialization_mode().unwrap_err();
        assert!(err.msg.contains("pressure_angle_nominal"), "{}", err.msg);
    }

    #[test]
    fn truncated_or_corrupted_states_are_errors() {
        // A state taken before initialisation has no simulator part, so this runs without
        // the dynamics core.
        let mut i = instance();
        i.set_real(&[vr("module"), vr("speed_in")], &[3e-3, 200.0])
            .unwrap();
        let mut s = i.snapshot();
        let bytes = s.serialized().to_vec();
        let back = i.deserialize(&bytes).unwrap();
        assert_eq!(back.core.params, i.core.params);
        assert_eq!(back.core.inputs, i.core.inputs);
        assert_eq!(back.phase, Phase::Instantiated);
        for n in 0..bytes.len() {
            assert!(i.deserialize(&bytes[..n]).is_err(), "truncated to {n}");
        }
        for k in 0..bytes.len() {
            let mut bad = bytes.clone();
            bad[k] ^= 0x10;
            assert!(i.deserialize(&bad).is_err(), "byte {k} flipped");
        }
        // A larger buffer than needed is fine: the header gives the length.
        let mut longer = bytes.clone();
        longer.extend_from_slice(&[0xAA; 7]);
        assert!(i.deserialize(&longer).is_ok());
    }

    #[test]
    fn reset_restores_start_values() {
        let mut i = instance();
        i.set_real(&[vr("module"), vr("speed_in")], &[3e-3, 200.0])
            .unwrap();
        i.setup_experiment(None, 2.0, None).unwrap();
        i.reset().unwrap();
        assert_eq!(i.core.params, Params::default());
        assert_eq!(i.core.inputs, variables::default_inputs());
        assert_eq!(i.time(), 0.0);
        assert_eq!(i.phase, Phase::Instantiated);
    }

    #[test]
    fn masks_follow_the_standard() {
        assert!(!Phase::Instantiated.allowed(mask::DO_STEP));
        assert!(Phase::StepComplete.allowed(mask::DO_STEP));
        assert!(!Phase::Instantiated.allowed(mask::GET));
        assert!(Phase::Error.allowed(mask::GET));
        assert!(!Phase::Terminated.allowed(mask::SET));
        assert!(!Phase::Fatal.allowed(mask::NOT_IN_PROGRESS));
        assert!(Phase::Error.allowed(mask::NOT_IN_PROGRESS));
    }
}
