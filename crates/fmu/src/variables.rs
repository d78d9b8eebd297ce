//! The FMU's variable table: the single source of truth for value references, get/set,
//! `modelDescription.xml`, the HTML documentation and the interface table in `docs/fmu.md`.
//!
//! Each row holds the name, value reference, unit, display unit, description and a binding
//! (how the value is read and written). The FMI type, causality, variability and `initial`
//! attribute all follow from the binding, so an illegal combination cannot be written down:
//! parameters are `parameter`/`fixed`/`exact`, inputs are `input`/`continuous` (no
//! `initial`, as the standard requires), Real outputs `output`/`continuous`/`calculated`,
//! Integer outputs `output`/`discrete`/`calculated`.
//!
//! The value reference of a row is its index in [`VARIABLES`] plus [`FIRST_VR`] (checked at
//! compile time), so a lookup is an index, not a search: libcosim reads every Real variable
//! after every step.

use gearpair_core::geometry::Geometry;
use gearpair_core::params::{BacklashModel, InitialState, Params, StiffnessModel};
use gearpair_core::simulator::Outputs;
use std::f64::consts::PI;

pub use fmi_layer::{Causality, Initial, Start, UnitDef, VarType, Variability};
use fmi_layer::{ModelInfo, StateFormat, VarInfo, exps};

/// The three inputs, in the order of `Simulator::set_inputs`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    /// Pinion speed Ω_p (rad/s).
    Speed = 0,
    /// Drive torque on the pinion T_p (N·m).
    DriveTorque = 1,
    /// Load torque on the gear T_g (N·m).
    LoadTorque = 2,
}

/// Start values of the inputs, derived from the core's default operating point
/// (`Params::default()`: 1500 rpm, T_p = 10 N·m, balanced load T_p r_bg / r_bp).
pub fn default_inputs() -> [f64; 3] {
    let p = Params::default();
    // The balanced load exactly as the core computes it for `load_torque = None`
    // (T_p r_bg / r_bp, same operation order), so that the FMU at its start values and the
    // native library at its defaults get bit-identical inputs. Should the geometry ever be
    // invalid the tooth ratio is the same number.
    let load = Geometry::new(&p)
        .map(|g| p.drive_torque * g.r_bg / g.r_bp)
        .unwrap_or(p.drive_torque * p.teeth_gear as f64 / p.teeth_pinion as f64);
    [rpm_to_rad_s(p.speed_rpm), p.drive_torque, load]
}

/// rpm → rad/s, as the core converts `speed_rpm`.
pub fn rpm_to_rad_s(rpm: f64) -> f64 {
    rpm * PI / 30.0
}

pub fn rad_s_to_rpm(w: f64) -> f64 {
    w * 30.0 / PI
}

/// Why an Integer or Boolean parameter value cannot be stored.
pub type SetError = String;

/// How a variable is read and written.
#[derive(Clone, Copy)]
pub enum Binding {
    Input(Input),
    RealOut(fn(&Outputs) -> f64),
    IntOut(fn(&Outputs) -> i32),
    /// A Real parameter: getter and setter on [`Params`] (setters may convert units).
    RealParam(fn(&Params) -> f64, fn(&mut Params, f64)),
    /// An Integer parameter; the setter rejects values that the field cannot represent.
    IntParam(
        fn(&Params) -> i32,
        fn(&mut Params, i32) -> Result<(), SetError>,
    ),
    BoolParam(fn(&Params) -> bool, fn(&mut Params, bool)),
}

/// One row of the table.
#[derive(Clone, Copy)]
pub struct Variable {
    pub name: &'static str,
    pub vr: u32,
    /// Unit name (defined in [`UNITS`]); `None` for dimensionless quantities and
    /// Integer/Boolean variables.
    pub unit: Option<&'static str>,
    pub display_unit: Option<&'static str>,
    /// Smallest and largest value (Integer switches only; derived from the core's enums).
    pub range: Option<(i32, i32)>,
    pub description: &'static str,
    pub binding: Binding,
}

impl Variable {
    pub fn var_type(&self) -> VarType {
        match self.binding {
            Binding::Input(_) | Binding::RealOut(_) | Binding::RealParam(..) => VarType::Real,
            Binding::IntOut(_) | Binding::IntParam(..) => VarType::Integer,
            Binding::BoolParam(..) => VarType::Boolean,
        }
    }

    pub fn causality(&self) -> Causality {
        match self.binding {
            Binding::Input(_) => Causality::Input,
            Binding::RealOut(_) | Binding::IntOut(_) => Causality::Output,
            Binding::RealParam(..) | Binding::IntParam(..) | Binding::BoolParam(..) => {
                Causality::Parameter
            }
        }
    }

    pub fn variability(&self) -> Variability {
        match self.binding {
            Binding::Input(_) | Binding::RealOut(_) => Variability::Continuous,
            Binding::IntOut(_) => Variability::Discrete,
            Binding::RealParam(..) | Binding::IntParam(..) | Binding::BoolParam(..) => {
                Variability::Fixed
            }
        }
    }

    /// The `initial` attribute; `None` where the standard forbids it (inputs).
    pub fn initial(&self) -> Option<Initial> {
        self.info().initial()
    }

    /// The start value (parameters: the core's defaults; inputs: [`default_inputs`]).
    pub fn start(&self) -> Option<Start> {
        let p = Params::default();
        match self.binding {
            Binding::RealOut(_) | Binding::IntOut(_) => None,
            Binding::Input(i) => Some(Start::Real(default_inputs()[i as usize])),
            Binding::RealParam(get, _) => Some(Start::Real(get(&p))),
            Binding::IntParam(get, _) => Some(Start::Integer(get(&p))),
            Binding::BoolParam(get, _) => Some(Start::Boolean(get(&p))),
        }
    }

    /// The row as the FMI layer describes it.
    pub fn info(&self) -> VarInfo {
        VarInfo {
            name: self.name,
            vr: self.vr,
            var_type: self.var_type(),
            causality: self.causality(),
            variability: self.variability(),
            start: self.start(),
            unit: self.unit,
            display_unit: self.display_unit,
            range: self.range,
            description: self.description,
        }
    }

    /// The `Params` field a parameter row stands for (its own name unless renamed).
    pub fn params_field(&self) -> Option<&'static str> {
        if self.causality() != Causality::Parameter {
            return None;
        }
        Some(
            RENAMED_FIELDS
                .iter()
                .find(|(fmu, _)| *fmu == self.name)
                .map_or(self.name, |(_, field)| field),
        )
    }
}

/// FMU names that differ from the `Params` field they set, and why:
/// - `pressure_angle_nominal` is α0 in rad (SI in the XML, display unit deg) while the core
///   keeps `pressure_angle_deg`;
/// - `backlash_nominal` is b0: the name `backlash` is the output b_t(t).
pub const RENAMED_FIELDS: [(&str, &str); 2] = [
    ("pressure_angle_nominal", "pressure_angle_deg"),
    ("backlash_nominal", "backlash"),
];

/// `Params` fields that are not parameters of the FMU because an input sets them when the
/// simulator is built (`fmi2ExitInitializationMode`): FMU input name for each field.
pub const INPUT_FIELDS: [(&str, &str); 3] = [
    ("speed_rpm", "speed_in"),
    ("drive_torque", "torque_in"),
    ("load_torque", "torque_load"),
];

/// The FMU variable that stands for a `Params` field (for error messages).
pub fn fmu_name_of_field(field: &str) -> &str {
    if let Some((fmu, _)) = RENAMED_FIELDS.iter().find(|(_, f)| *f == field) {
        return fmu;
    }
    if let Some((_, input)) = INPUT_FIELDS.iter().find(|(f, _)| *f == field) {
        return input;
    }
    field
}

fn set_u32(field: &'static str, dst: &mut u32, v: i32) -> Result<(), SetError> {
    *dst = u32::try_from(v).map_err(|_| format!("`{field}` = {v} is invalid: must be >= 0"))?;
    Ok(())
}

fn code_error(field: &str, v: i32, n: usize) -> SetError {
    format!(
        "`{field}` = {v} is invalid: must be an integer in [0, {}]",
        n - 1
    )
}

macro_rules! real_param {
    ($vr:expr, $field:ident, $unit:expr, $disp:expr, $desc:expr) => {
        Variable {
            name: stringify!($field),
            vr: $vr,
            unit: $unit,
            display_unit: $disp,
            range: None,
            description: $desc,
            binding: Binding::RealParam(|p| p.$field, |p, v| p.$field = v),
        }
    };
}

macro_rules! real_out {
    ($vr:expr, $name:expr, $get:expr, $unit:expr, $disp:expr, $desc:expr) => {
        Variable {
            name: $name,
            vr: $vr,
            unit: $unit,
            display_unit: $disp,
            range: None,
            description: $desc,
            binding: Binding::RealOut($get),
        }
    };
}

const M: Option<&str> = Some("m");
const MPS: Option<&str> = Some("m/s");
const RAD: Option<&str> = Some("rad");
const RADPS: Option<&str> = Some("rad/s");
const NEWTON: Option<&str> = Some("N");
const NM: Option<&str> = Some("N.m");
const NPM: Option<&str> = Some("N/m");
const KG: Option<&str> = Some("kg");
const KGM2: Option<&str> = Some("kg.m2");
const SEC: Option<&str> = Some("s");
const UM: Option<&str> = Some("um");
const MM: Option<&str> = Some("mm");
const DEG: Option<&str> = Some("deg");
const RPM: Option<&str> = Some("rpm");
const NPUM: Option<&str> = Some("N/um");
const NONE: Option<&str> = None;

/// The value reference of the first row of [`VARIABLES`].
///
/// Value reference 0 was an explicit independent variable `time`. FMI 2.0 needs none (a
/// Co-Simulation master has its own time), and FMI Library (libcosim) printed "Start
/// attribute is required" for it twice per load; it was removed, and the other value
/// references stayed where they were, so that masters' configurations by value reference
/// keep working.
pub const FIRST_VR: u32 = 1;

/// Every variable of the FMU; the value reference is the index plus [`FIRST_VR`].
pub static VARIABLES: &[Variable] = &[
    // --- inputs ---
    Variable {
        name: "speed_in",
        vr: 1,
        unit: RADPS,
        display_unit: RPM,
        range: None,
        description: "Pinion speed Omega_p (nominal rotation; the mesh phase integrates it)",
        binding: Binding::Input(Input::Speed),
    },
    Variable {
        name: "torque_in",
        vr: 2,
        unit: NM,
        display_unit: NONE,
        range: None,
        description: "Drive torque T_p on the pinion",
        binding: Binding::Input(Input::DriveTorque),
    },
    Variable {
        name: "torque_load",
        vr: 3,
        unit: NM,
        display_unit: NONE,
        range: None,
        description: "Load torque T_g on the gear (start: balanced value T_p r_bg / r_bp)",
        binding: Binding::Input(Input::LoadTorque),
    },
    // --- outputs ---
    real_out!(
        4,
        "mesh_force",
        |o| o.mesh_force,
        NEWTON,
        NONE,
        "Mesh force F_m along the line of action (positive on the drive flank)"
    ),
    real_out!(
        5,
        "dte",
        |o| o.dte,
        M,
        UM,
        "Dynamic transmission error delta"
    ),
    real_out!(
        6,
        "dte_rate",
        |o| o.dte_rate,
        MPS,
        NONE,
        "Rate of the dynamic transmission error"
    ),
    real_out!(
        7,
        "x_p",
        |o| o.x_p,
        M,
        UM,
        "Pinion displacement along the line of centres"
    ),
    real_out!(
        8,
        "y_p",
        |o| o.y_p,
        M,
        UM,
        "Pinion displacement perpendicular to the line of centres"
    ),
    real_out!(
        9,
        "theta_p",
        |o| o.theta_p,
        RAD,
        NONE,
        "Pinion vibratory rotation about the nominal rotation"
    ),
    real_out!(
        10,
        "x_g",
        |o| o.x_g,
        M,
        UM,
        "Gear displacement along the line of centres"
    ),
    real_out!(
        11,
        "y_g",
        |o| o.y_g,
        M,
        UM,
        "Gear displacement perpendicular to the line of centres"
    ),
    real_out!(
        12,
        "theta_g",
        |o| o.theta_g,
        RAD,
        NONE,
        "Gear vibratory rotation about the nominal rotation"
    ),
    real_out!(13, "vx_p", |o| o.vx_p, MPS, NONE, "Pinion velocity in x"),
    real_out!(14, "vy_p", |o| o.vy_p, MPS, NONE, "Pinion velocity in y"),
    real_out!(
        15,
        "omega_p",
        |o| o.omega_p,
        RADPS,
        NONE,
        "Pinion vibratory angular velocity (d theta_p / dt)"
    ),
    real_out!(16, "vx_g", |o| o.vx_g, MPS, NONE, "Gear velocity in x"),
    real_out!(17, "vy_g", |o| o.vy_g, MPS, NONE, "Gear velocity in y"),
    real_out!(
        18,
        "omega_g",
        |o| o.omega_g,
        RADPS,
        NONE,
        "Gear vibratory angular velocity (d theta_g / dt)"
    ),
    real_out!(
        19,
        "backlash",
        |o| o.backlash,
        M,
        UM,
        "Half backlash b_t along the line of action (time-varying models: b0 + L0 (inv alpha - inv alpha0))"
    ),
    real_out!(
        20,
        "backlash_rate",
        |o| o.backlash_rate,
        MPS,
        NONE,
        "Rate of the half backlash"
    ),
    real_out!(
        21,
        "pressure_angle",
        |o| o.pressure_angle,
        RAD,
        DEG,
        "Operating pressure angle alpha(t)"
    ),
    real_out!(
        22,
        "line_of_action_angle",
        |o| o.line_of_action_angle,
        RAD,
        DEG,
        "Line-of-action angle psi used to project the mesh force"
    ),
    real_out!(
        23,
        "center_distance",
        |o| o.center_distance,
        M,
        MM,
        "Operating centre distance a(t)"
    ),
    real_out!(
        24,
        "mesh_stiffness",
        |o| o.mesh_stiffness,
        NPM,
        NPUM,
        "Mesh stiffness k_m(t)"
    ),
    real_out!(
        25,
        "mesh_phase",
        |o| o.mesh_phase,
        NONE,
        NONE,
        "Mesh phase phi in [0, 1): fraction of a base pitch since a pair entered contact"
    ),
    Variable {
        name: "contact",
        vr: 26,
        unit: NONE,
        display_unit: NONE,
        range: Some((-1, 1)),
        description: "Contact state: 1 drive flank, 0 separated (inside the backlash), -1 back flank",
        binding: Binding::IntOut(|o| o.contact.code()),
    },
    Variable {
        name: "contact_losses",
        vr: 27,
        unit: NONE,
        display_unit: NONE,
        range: None,
        description: "Number of transitions from drive-flank contact to separation since the start",
        binding: Binding::IntOut(|o| saturate(o.contact_losses)),
    },
    Variable {
        name: "back_flank_impacts",
        vr: 28,
        unit: NONE,
        display_unit: NONE,
        range: None,
        description: "Number of transitions into back-flank contact since the start",
        binding: Binding::IntOut(|o| saturate(o.back_flank_impacts)),
    },
    real_out!(
        29,
        "speed_out",
        |o| o.gear_speed,
        RADPS,
        RPM,
        "Gear speed Omega_p z_p / z_g + d theta_g / dt"
    ),
    real_out!(
        30,
        "torque_reaction",
        |o| o.torque_reaction,
        NM,
        NONE,
        "Torque of the mesh on the pinion shaft F_m r_bp (resists the drive torque)"
    ),
    real_out!(
        31,
        "bearing_force_p",
        |o| o.bearing_force_p,
        NEWTON,
        NONE,
        "Magnitude of the pinion bearing reaction force (spring + damper)"
    ),
    real_out!(
        32,
        "bearing_force_g",
        |o| o.bearing_force_g,
        NEWTON,
        NONE,
        "Magnitude of the gear bearing reaction force (spring + damper)"
    ),
    // --- parameters: geometry ---
    Variable {
        name: "teeth_pinion",
        vr: 33,
        unit: NONE,
        display_unit: NONE,
        range: None,
        description: "Number of pinion teeth z_p",
        binding: Binding::IntParam(
            |p| p.teeth_pinion as i32,
            |p, v| set_u32("teeth_pinion", &mut p.teeth_pinion, v),
        ),
    },
    Variable {
        name: "teeth_gear",
        vr: 34,
        unit: NONE,
        display_unit: NONE,
        range: None,
        description: "Number of gear teeth z_g",
        binding: Binding::IntParam(
            |p| p.teeth_gear as i32,
            |p, v| set_u32("teeth_gear", &mut p.teeth_gear, v),
        ),
    },
    real_param!(35, module, M, MM, "Module m"),
    real_param!(36, face_width, M, MM, "Face width b"),
    Variable {
        name: "pressure_angle_nominal",
        vr: 37,
        unit: RAD,
        display_unit: DEG,
        range: None,
        description: "Nominal (generating) pressure angle alpha0 (the core's pressure_angle_deg)",
        binding: Binding::RealParam(
            |p| p.pressure_angle_deg.to_radians(),
            |p, v| p.pressure_angle_deg = v.to_degrees(),
        ),
    },
    real_param!(
        38,
        bore_diameter_pinion,
        M,
        MM,
        "Bore diameter of the pinion body"
    ),
    real_param!(
        39,
        bore_diameter_gear,
        M,
        MM,
        "Bore diameter of the gear body"
    ),
    // --- material ---
    real_param!(
        40,
        youngs_modulus,
        Some("Pa"),
        Some("GPa"),
        "Young's modulus E"
    ),
    real_param!(41, poisson_ratio, NONE, NONE, "Poisson ratio nu"),
    real_param!(
        42,
        density,
        Some("kg/m3"),
        NONE,
        "Density rho of the gear bodies"
    ),
    // --- bodies ---
    real_param!(
        43,
        mass_pinion,
        KG,
        NONE,
        "Pinion mass; 0 = disc between bore and pitch radius"
    ),
    real_param!(
        44,
        mass_gear,
        KG,
        NONE,
        "Gear mass; 0 = disc between bore and pitch radius"
    ),
    real_param!(
        45,
        inertia_pinion,
        KGM2,
        NONE,
        "Pinion polar moment of inertia; 0 = derived from the disc"
    ),
    real_param!(
        46,
        inertia_gear,
        KGM2,
        NONE,
        "Gear polar moment of inertia; 0 = derived from the disc"
    ),
    // --- bearings ---
    real_param!(
        47,
        bearing_stiffness_pinion_x,
        NPM,
        NPUM,
        "Pinion bearing stiffness in x"
    ),
    real_param!(
        48,
        bearing_stiffness_pinion_y,
        NPM,
        NPUM,
        "Pinion bearing stiffness in y"
    ),
    real_param!(
        49,
        bearing_stiffness_gear_x,
        NPM,
        NPUM,
        "Gear bearing stiffness in x"
    ),
    real_param!(
        50,
        bearing_stiffness_gear_y,
        NPM,
        NPUM,
        "Gear bearing stiffness in y"
    ),
    real_param!(
        51,
        bearing_damping_ratio,
        NONE,
        NONE,
        "Bearing damping ratio zeta_b: c = 2 zeta_b sqrt(k m) per direction"
    ),
    Variable {
        name: "bearings_locked",
        vr: 52,
        unit: NONE,
        display_unit: NONE,
        range: None,
        description: "Lock the four bearing degrees of freedom (torsional-only model, fixed centre distance)",
        binding: Binding::BoolParam(|p| p.bearings_locked, |p, v| p.bearings_locked = v),
    },
    // --- mesh ---
    Variable {
        name: "stiffness_model",
        vr: 53,
        unit: NONE,
        display_unit: NONE,
        range: Some((0, StiffnessModel::ALL.len() as i32 - 1)),
        description: "Mesh stiffness model: 0 potential energy, 1 rectangular wave, 2 harmonic, 3 constant",
        binding: Binding::IntParam(
            |p| p.stiffness_model.code(),
            |p, v| {
                p.stiffness_model = StiffnessModel::from_code(v)
                    .ok_or_else(|| code_error("stiffness_model", v, StiffnessModel::ALL.len()))?;
                Ok(())
            },
        ),
    },
    real_param!(
        54,
        mesh_stiffness_mean,
        NPM,
        NPUM,
        "Mean mesh stiffness of the harmonic and constant models; 0 = mean of the potential-energy curve"
    ),
    real_param!(
        55,
        mesh_stiffness_harmonic_ratio,
        NONE,
        NONE,
        "Relative amplitude kappa of the harmonic stiffness model"
    ),
    real_param!(
        56,
        mesh_stiffness_single,
        NPM,
        NPUM,
        "Single-pair stiffness of the rectangular model; 0 = zone mean of the potential-energy curve"
    ),
    real_param!(
        57,
        mesh_stiffness_double,
        NPM,
        NPUM,
        "Double-pair stiffness of the rectangular model; 0 = zone mean of the potential-energy curve"
    ),
    real_param!(
        58,
        mesh_damping_ratio,
        NONE,
        NONE,
        "Mesh damping ratio xi_m: c_m = 2 xi_m sqrt(k_mean m_e)"
    ),
    // --- backlash ---
    Variable {
        name: "backlash_model",
        vr: 59,
        unit: NONE,
        display_unit: NONE,
        range: Some((0, BacklashModel::ALL.len() as i32 - 1)),
        description: "Backlash model: 0 fixed, 1 time-varying (paper), 2 time-varying with the consistent projection",
        binding: Binding::IntParam(
            |p| p.backlash_model.code(),
            |p, v| {
                p.backlash_model = BacklashModel::from_code(v)
                    .ok_or_else(|| code_error("backlash_model", v, BacklashModel::ALL.len()))?;
                Ok(())
            },
        ),
    },
    Variable {
        name: "backlash_nominal",
        vr: 60,
        unit: M,
        display_unit: UM,
        range: None,
        description: "Half backlash b0 along the line of action (the core's `backlash` parameter)",
        binding: Binding::RealParam(|p| p.backlash, |p, v| p.backlash = v),
    },
    // --- excitation ---
    real_param!(
        61,
        transmission_error_amplitude,
        M,
        UM,
        "Amplitude e_a of the static transmission error e(t) = e_a sin(2 pi phi)"
    ),
    Variable {
        name: "initial_state",
        vr: 62,
        unit: NONE,
        display_unit: NONE,
        range: Some((0, 1)),
        description: "Initial state: 0 static equilibrium under the mean stiffness, 1 rest (all zero)",
        binding: Binding::IntParam(
            |p| p.initial_state.code(),
            |p, v| {
                p.initial_state =
                    InitialState::from_code(v).ok_or_else(|| code_error("initial_state", v, 2))?;
                Ok(())
            },
        ),
    },
    // --- solver ---
    real_param!(
        63,
        rel_tol,
        NONE,
        NONE,
        "Relative tolerance of the adaptive integrator"
    ),
    real_param!(
        64,
        abs_tol,
        M,
        NONE,
        "Absolute tolerance on displacements (angles scaled by the base radius)"
    ),
    real_param!(
        65,
        max_step,
        SEC,
        NONE,
        "Largest integration step; 0 = automatic"
    ),
    real_param!(
        66,
        fixed_step,
        SEC,
        NONE,
        "Fixed-step mode when > 0 (tolerances ignored except for event location)"
    ),
    real_param!(
        67,
        event_tol,
        SEC,
        NONE,
        "Tolerance on the time of a contact switch"
    ),
    // --- added later; appended so that earlier value references stay put ---
    real_out!(
        68,
        "speed_pinion",
        |o| o.pinion_speed,
        RADPS,
        RPM,
        "Pinion speed Omega_p + d theta_p / dt"
    ),
];

/// Value reference = index + FIRST_VR, checked when the crate compiles.
const _: () = {
    let mut i = 0;
    while i < VARIABLES.len() {
        assert!(
            VARIABLES[i].vr as usize == i + FIRST_VR as usize,
            "value reference must equal the table index plus FIRST_VR"
        );
        i += 1;
    }
};

fn saturate(n: u64) -> i32 {
    i32::try_from(n).unwrap_or(i32::MAX)
}

/// Looks a variable up by value reference.
pub fn by_vr(vr: u32) -> Option<&'static Variable> {
    VARIABLES.get(vr.checked_sub(FIRST_VR)? as usize)
}

pub fn by_name(name: &str) -> Option<&'static Variable> {
    VARIABLES.iter().find(|v| v.name == name)
}

/// Every unit that a variable may name. Only the ones in use are written to the XML.
pub static UNITS: &[UnitDef] = &[
    UnitDef {
        name: "s",
        exponents: exps(0, 0, 1, 0),
        factor: 1.0,
        display: &[("ms", 1e3)],
    },
    UnitDef {
        name: "m",
        exponents: exps(0, 1, 0, 0),
        factor: 1.0,
        display: &[("mm", 1e3), ("um", 1e6)],
    },
    UnitDef {
        name: "m/s",
        exponents: exps(0, 1, -1, 0),
        factor: 1.0,
        display: &[("mm/s", 1e3)],
    },
    UnitDef {
        name: "rad",
        exponents: exps(0, 0, 0, 1),
        factor: 1.0,
        display: &[("deg", 180.0 / PI)],
    },
    UnitDef {
        name: "rad/s",
        exponents: exps(0, 0, -1, 1),
        factor: 1.0,
        display: &[("rpm", 30.0 / PI)],
    },
    UnitDef {
        name: "N",
        exponents: exps(1, 1, -2, 0),
        factor: 1.0,
        display: &[("kN", 1e-3)],
    },
    UnitDef {
        name: "N.m",
        exponents: exps(1, 2, -2, 0),
        factor: 1.0,
        display: &[],
    },
    UnitDef {
        name: "N/m",
        exponents: exps(1, 0, -2, 0),
        factor: 1.0,
        display: &[("N/um", 1e-6)],
    },
    UnitDef {
        name: "Pa",
        exponents: exps(1, -1, -2, 0),
        factor: 1.0,
        display: &[("GPa", 1e-9)],
    },
    UnitDef {
        name: "kg",
        exponents: exps(1, 0, 0, 0),
        factor: 1.0,
        display: &[],
    },
    UnitDef {
        name: "kg.m2",
        exponents: exps(1, 2, 0, 0),
        factor: 1.0,
        display: &[],
    },
    UnitDef {
        name: "kg/m3",
        exponents: exps(1, -3, 0, 0),
        factor: 1.0,
        display: &[],
    },
];

/// What the model tells the FMI layer: identity, variables, units, documentation text.
pub fn info() -> &'static ModelInfo {
    // Built on first use and kept for the life of the process (a few kilobytes; the start
    // values come from the core's defaults, which are not const).
    static INFO: std::sync::OnceLock<ModelInfo> = std::sync::OnceLock::new();
    INFO.get_or_init(|| {
        ModelInfo::new(
            MODEL_IDENTIFIER,
            "6-DOF bending-torsional spur gear pair with fixed or time-varying backlash, time-varying mesh stiffness and mesh damping",
            env!("CARGO_PKG_VERSION"),
            env!("CARGO_PKG_LICENSE"),
            "crates/fmu/src/variables.rs",
            (0.0, 0.1, 1e-4),
            VARIABLES.iter().map(Variable::info).collect(),
            UNITS,
            crate::docs::SUMMARY,
            "set the parameter rel_tol instead",
            StateFormat {
                magic: *STATE_FILE_MAGIC,
                version: STATE_LAYOUT_VERSION,
            },
        )
    })
}

/// `modelIdentifier`: the binary is `binaries/linux64/SpurGearPair.so`.
pub const MODEL_IDENTIFIER: &str = "SpurGearPair";

/// Magic number and layout version of this model's serialised FMU states (the envelope is
/// the layer's, see `fmi_layer`'s state module). Version 1 had no interface fingerprint.
pub const STATE_FILE_MAGIC: &[u8; 8] = b"SGPFMU2S";
pub const STATE_LAYOUT_VERSION: u32 = 2;

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    #[test]
    fn names_are_unique_and_units_defined() {
        let mut names = BTreeSet::new();
        for v in VARIABLES {
            assert!(names.insert(v.name), "duplicate variable name {}", v.name);
            if let Some(u) = v.unit {
                let def = UNITS.iter().find(|d| d.name == u);
                let def = def.unwrap_or_else(|| panic!("{}: unit {u} undefined", v.name));
                if let Some(d) = v.display_unit {
                    assert!(
                        def.display.iter().any(|(n, _)| *n == d),
                        "{}: display unit {d} not defined for {u}",
                        v.name
                    );
                }
            } else {
                assert!(
                    v.display_unit.is_none(),
                    "{}: display unit without unit",
                    v.name
                );
            }
            if v.var_type() != VarType::Real {
                assert!(
                    v.unit.is_none(),
                    "{}: only Real variables carry units",
                    v.name
                );
            }
        }
    }

    /// Every `Params` field is an FMU parameter or set from an input: adding a field to the
    /// core without exposing it makes this fail.
    #[test]
    fn every_params_field_is_exposed() {
        let json = serde_json::to_value(Params::default()).unwrap();
        let fields: BTreeSet<String> = json.as_object().unwrap().keys().cloned().collect();
        let mut exposed: BTreeSet<String> = VARIABLES
            .iter()
            .filter_map(|v| v.params_field())
            .map(str::to_owned)
            .collect();
        exposed.extend(INPUT_FIELDS.iter().map(|(f, _)| f.to_string()));
        assert_eq!(fields, exposed);
    }

    #[test]
    fn parameter_setters_round_trip_the_start_values() {
        for v in VARIABLES {
            let mut p = Params::default();
            match v.binding {
                Binding::RealParam(get, set) => {
                    let x = get(&p) * 1.5 + 1e-3;
                    set(&mut p, x);
                    let back = get(&p);
                    assert!(
                        (back - x).abs() <= 1e-15 * x.abs(),
                        "{}: {back} != {x}",
                        v.name
                    );
                }
                Binding::IntParam(get, set) => {
                    let x = get(&p);
                    set(&mut p, x).unwrap();
                    assert_eq!(get(&p), x, "{}", v.name);
                }
                Binding::BoolParam(get, set) => {
                    set(&mut p, !get(&Params::default()));
                    assert_ne!(get(&p), get(&Params::default()), "{}", v.name);
                }
                _ => {}
            }
        }
    }

    #[test]
    fn integer_setters_reject_what_the_field_cannot_hold() {
        let mut p = Params::default();
        for (name, bad) in [
            ("teeth_pinion", -1),
            ("backlash_model", 3),
            ("stiffness_model", -1),
            ("initial_state", 2),
        ] {
            let Binding::IntParam(_, set) = by_name(name).unwrap().binding else {
                panic!("{name} is not an Integer parameter")
            };
            let err = set(&mut p, bad).unwrap_err();
            assert!(err.contains(name), "{err}");
        }
        assert_eq!(
            p,
            Params::default(),
            "a rejected value must not change the parameters"
        );
    }

    #[test]
    fn input_starts_are_the_default_operating_point() {
        let [w, tp, tg] = default_inputs();
        assert!((rad_s_to_rpm(w) - 1500.0).abs() < 1e-9);
        assert_eq!(tp, 10.0);
        assert!((tg - 10.0 * 41.0 / 27.0).abs() < 1e-12, "{tg}");
        assert_eq!(fmu_name_of_field("speed_rpm"), "speed_in");
        assert_eq!(fmu_name_of_field("backlash"), "backlash_nominal");
        assert_eq!(fmu_name_of_field("module"), "module");
    }
}
