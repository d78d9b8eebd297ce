//! SpurGearPair core: 6-DOF bending–torsional dynamics of a spur gear pair with fixed and
//! time-varying backlash, time-varying mesh stiffness and mesh damping.
//!
//! This crate holds the physics and the integrator and does no I/O beyond reading a
//! parameter file: the analyses (`gearpair-analysis`), the CLI (`gearpair`) and the FMU
//! (`gearpair-fmu`) are built on its [`Simulator`]. `docs/model.md` states every equation
//! exactly as implemented here.

pub mod derived;
pub mod geometry;
pub mod modal;
pub mod model;
pub mod outputs;
pub mod params;
pub mod reference;
pub mod simulator;
pub mod solver;
pub mod stiffness;
pub mod units;

pub use outputs::{OUTPUTS, Output};
pub use params::{
    BacklashModel, Design, InitialConditions, InitialState, OperatingPoint, PARAMETERS, ParamError,
    Params, SolverSettings, StiffnessModel,
};
pub use simulator::{Contact, InputError, Outputs, SimError, Simulator, StateError};
