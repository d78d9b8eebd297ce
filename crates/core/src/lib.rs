//! SpurGearPair core: 6-DOF bending–torsional dynamics of a spur gear pair with fixed and
//! time-varying backlash, time-varying mesh stiffness and mesh damping.
//!
//! This crate holds the physics and the integrator and does no I/O beyond reading a
//! parameter file: the analyses (`gearpair-analysis`), the CLI (`gearpair`) and the FMU
//! (`gearpair-fmu`) are built on its [`Simulator`]. `docs/model.md` states every equation
//! exactly as implemented here.
//!
//! Elementary functions (sin, cos, tan, their inverses, pow, hypot, log2) come from the
//! `libm` crate, a pure-Rust port of musl's, not from the platform's C library: glibc,
//! msvcrt and the others differ in the last bit for some arguments, and an adaptive
//! integrator turns a last-bit difference into a different step sequence. With one
//! implementation everywhere, the FMU's Linux, Windows and aarch64 binaries give the same
//! bits (`tests/python/test_platforms.py`). `f64::sqrt` is exactly rounded by IEEE 754, so
//! it stays.

pub mod derived;
mod exponential;
pub mod geometry;
pub mod jacobian;
pub mod modal;
pub mod model;
pub mod outputs;
pub mod params;
pub mod reference;
pub mod simulator;
pub mod solver;
pub mod stiffness;
pub mod units;
pub mod variational;

// What a user of the library imports: the simulator with its parameters, inputs, outputs and
// errors, the parameter and output tables and the unit conversions. The modules stay public
// for the rest (linearised modes, derived quantities, geometry, mesh stiffness, the model's
// right-hand side).
pub use outputs::{OUTPUTS, Output, output};
pub use params::{
    BacklashModel, Design, DriveMode, InitialConditions, InitialState, IntegratorChoice,
    OperatingPoint, PARAMETERS, ParamError, Parameter, Params, SolverSettings, StiffnessModel,
    Value, parameter,
};
pub use simulator::{
    Contact, DEFAULT_MAX_STEPS_PER_CALL, InputError, Inputs, Outputs, SimError, Simulator,
    StateError, StepsTaken,
};
pub use solver::{Counters, SolverOptions, SwitchEvent};
pub use units::{Unit, rad_s_to_rpm, rpm_to_rad_s};
pub use variational::{Flow, FlowError, FlowSetup};
