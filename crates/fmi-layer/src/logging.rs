//! Logging: the master's logger callback, the log categories and their flags.

use crate::types::{fmi2ComponentEnvironment, fmi2Status};
use std::ffi::CString;

/// The FMI logger and the callbacks structure (see [`crate::types`]).
pub(crate) use crate::types::{fmi2CallbackFunctions as Callbacks, fmi2CallbackLogger as LoggerFn};

/// Log categories: name and description. `fmi2SetDebugLogging` accepts exactly these.
pub const LOG_CATEGORIES: [(&str, &str); 4] = [
    (
        "logEvents",
        "Lifecycle events: initialisation, reset, termination, FMU state restored",
    ),
    (
        "logStatusWarning",
        "Messages reported with status fmi2Warning",
    ),
    (
        "logStatusError",
        "Messages reported with status fmi2Error (on even when debug logging is off)",
    ),
    ("logCalls", "Every FMI function call and its status"),
];

/// A number as messages print it: Rust's `{}` writes a float's whole fixed-point form
/// (309 digits for 1e308), so magnitudes of 1e6 and more or below 1e-4 are written in
/// exponent form (`1e308`, `-1e-6`), the rest as `{}` does; both give the shortest digits
/// that read back to the value. (The layer depends on no model crate; the gear pair's core
/// formats its own messages the same way, `gearpair_core::params::Compact`.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Compact(pub f64);

impl std::fmt::Display for Compact {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let x = self.0;
        if x == 0.0 || !x.is_finite() || (1e-4..1e6).contains(&x.abs()) {
            write!(f, "{x}")
        } else {
            write!(f, "{x:e}")
        }
    }
}

/// Where log messages go.
pub enum Sink {
    C {
        logger: LoggerFn,
        env: fmi2ComponentEnvironment,
    },
    /// An FMI 3.0 master's `fmi3LogMessageCallback` (not variadic, no instance name).
    C3 {
        logger: crate::fmi3::types::fmi3LogMessageCallback,
        env: crate::fmi3::types::fmi3InstanceEnvironment,
    },
    /// Collected in memory (unit tests of models and of the state machine, no C involved).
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
pub(crate) fn logger_depth() -> u32 {
    LOGGER_DEPTH.with(|d| d.get())
}

/// Calls an FMI 3.0 logger (the message is passed as plain text: FMI 3.0's logger is not
/// a printf format).
///
/// # Safety
/// `logger` must be a valid FMI 3.0 logger for `env`.
pub(crate) unsafe fn log_to_c3(
    logger: crate::fmi3::types::fmi3LogMessageCallback,
    env: crate::fmi3::types::fmi3InstanceEnvironment,
    status: fmi2Status,
    category: &str,
    msg: &str,
) {
    let text = |s: &str| CString::new(s.replace('\0', "\\0")).unwrap_or_default();
    let (category, msg) = (
        text(category),
        text(&crate::fmi3::instance::fmi3_names(msg)),
    );
    LOGGER_DEPTH.with(|d| d.set(d.get().saturating_add(1)));
    // SAFETY: the strings live until the call returns; the caller vouches for the logger.
    unsafe { logger(env, status.into(), category.as_ptr(), msg.as_ptr()) };
    LOGGER_DEPTH.with(|d| d.set(d.get().saturating_sub(1)));
}

/// Calls a C logger.
///
/// # Safety
/// `logger` must be a valid FMI logger for `env`.
pub(crate) unsafe fn log_to_c(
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
    pub(crate) fn new(logging_on: bool) -> LogFlags {
        LogFlags {
            events: logging_on,
            warning: true,
            error: true,
            calls: false,
        }
    }
    pub(crate) fn get_mut(&mut self, category: &str) -> Option<&mut bool> {
        match category {
            "logEvents" => Some(&mut self.events),
            "logStatusWarning" => Some(&mut self.warning),
            "logStatusError" => Some(&mut self.error),
            "logCalls" => Some(&mut self.calls),
            _ => None,
        }
    }
    pub(crate) fn enabled(&self, category: &str) -> bool {
        match category {
            "logEvents" => self.events,
            "logStatusWarning" => self.warning,
            "logStatusError" => self.error,
            "logCalls" => self.calls,
            _ => true,
        }
    }
}
