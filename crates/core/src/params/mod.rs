//! Model parameters by role — design data, operating point, solver settings, initial state —
//! each described once in the `parameters!` table below ([`PARAMETERS`], one [`Parameter`]
//! per row), from which the group structs, validation, parameter files, the CLI's listing,
//! the FMU's variables and `docs/parameters.md` are generated.
//!
//! Defaults are the paper's Table 1 (27/41 teeth, module 2.5 mm, face width 10 mm,
//! E = 207 GPa, α0 = 20°, ξ_m = 0.25, b0 = 1e-4 m) plus documented assumptions for what the
//! paper leaves out (see `docs/model.md`, section "Parameters").
//!
//! Every value is stored in SI units (m, kg, s, N, rad). Each parameter has one name, the
//! same in this library, parameter files, the CLI, the FMU and CSV files; files may write a
//! value with a unit (`pinion_speed = "1500 rpm"`), and former names are still read with a
//! deprecation note.

mod file;
mod table;

pub use file::{FileNotes, parse_assignment};
pub use table::{Alias, ChoiceItem, Kind, Limits, ParamType, Parameter, Role, Value};
pub(crate) use table::{choice, parameters};

use crate::units::{self, Unit};

choice! {
    /// How the backlash b_t and the line-of-action angle ψ are computed.
    pub enum BacklashModel {
        #[default]
        Fixed = 0, "fixed", "b_t = b0, ψ = α0 (paper, fixed backlash)";
        TimeVarying = 1, "time_varying" | "tv",
            "b_t = b0 + L0 (inv α(t) − inv α0), ψ = α(t) − β(t) (paper eqs. 1–3)";
        TimeVaryingConsistent = 2, "time_varying_consistent" | "consistent",
            "time-varying backlash with the consistent projection: δ from y and θ only, ψ = α0, b_t(a) through a radial force from the same elastic energy";
    }
}

choice! {
    /// How the mesh stiffness k_m varies over one mesh period.
    pub enum StiffnessModel {
        #[default]
        PotentialEnergy = 0, "potential_energy" | "pe",
            "potential-energy curve from the tooth geometry";
        Rectangular = 1, "rectangular",
            "rectangular wave: k_double over the double-contact fraction ε − 1, k_single elsewhere";
        Harmonic = 2, "harmonic", "k̄ (1 + κ cos 2πφ)";
        Constant = 3, "constant", "k̄";
    }
}

choice! {
    /// What drives the rotation of the pair.
    pub enum DriveMode {
        #[default]
        Speed = 0, "speed",
            "speed-driven (paper): the pinion speed sets a nominal rotation and the mesh phase; the torques act on the vibratory rotations about it";
        Torque = 1, "torque",
            "torque-driven: pinion and gear rotate freely under the drive and load torques, the mesh phase follows the pinion angle, the pinion speed is only the initial speed";
    }
}

choice! {
    /// Which integrator advances the equations of motion (docs/model.md §8).
    pub enum IntegratorChoice {
        #[default]
        DormandPrince = 0, "dormand_prince" | "dopri5",
            "Dormand–Prince 5(4) with step control: every model";
        Exponential = 1, "exponential",
            "exponential propagation zone by zone (speed-driven, adaptive steps): with fixed backlash exact for constant or rectangular stiffness and sixth-order Magnus propagators held to the tolerances for potential-energy or harmonic stiffness; with time-varying backlash and constant or rectangular stiffness an exponential Runge–Kutta method on each zone's linearisation, its defect held to the tolerances; Dormand–Prince otherwise and after a contact switch to the end of its zone";
        Auto = 2, "auto",
            "exponential where it applies, except from an input change that follows the previous one within 40 mesh periods until the inputs have been held for 40 periods; Dormand–Prince otherwise";
    }
}

choice! {
    /// Where a simulation starts.
    pub enum InitialState {
        #[default]
        Equilibrium = 0, "equilibrium",
            "static equilibrium of the loaded pair under the mean stiffness (teeth in contact, bearings deflected)";
        Rest = 1, "rest", "all displacements and velocities zero (δ = −e(0))";
    }
}

// Units of the table, short.
const NONE: Option<&Unit> = None;
const M: Option<&Unit> = Some(&units::METRE);
const RAD: Option<&Unit> = Some(&units::RADIAN);
const RAD_S: Option<&Unit> = Some(&units::RADIAN_PER_SECOND);
const N_M: Option<&Unit> = Some(&units::NEWTON_METRE);
const N_PER_M: Option<&Unit> = Some(&units::NEWTON_PER_METRE);
const PA: Option<&Unit> = Some(&units::PASCAL);
const KG: Option<&Unit> = Some(&units::KILOGRAM);
const KG_M2: Option<&Unit> = Some(&units::KILOGRAM_METRE2);
const KG_PER_M3: Option<&Unit> = Some(&units::KILOGRAM_PER_METRE3);
const S: Option<&Unit> = Some(&units::SECOND);

/// Largest torque accepted (N·m): far beyond any spur pair of this kind, small enough that
/// forces stay finite.
const MAX_TORQUE: f64 = 1e7;

parameters! {
    /// The gear pair as built (paper Table 1 and the assumptions for what it leaves out).
    Design in design, Role::Design => {
        teeth_pinion: u32 = 27 => {
            "Number of pinion teeth z_p (Table 1)",
            unit: NONE, display: None, limits: Limits::Integer(5, 10_000), aliases: [],
        },
        teeth_gear: u32 = 41 => {
            "Number of gear teeth z_g (Table 1)",
            unit: NONE, display: None, limits: Limits::Integer(5, 10_000), aliases: [],
        },
        module: f64 = 2.5e-3 => {
            "Module m (Table 1)",
            unit: M, display: Some("mm"), limits: Limits::Positive, aliases: [],
        },
        face_width: f64 = 10e-3 => {
            "Face width b (Table 1)",
            unit: M, display: Some("mm"), limits: Limits::Positive, aliases: [],
        },
        pressure_angle_nominal: f64 = 20f64.to_radians() => {
            "Nominal (generating) pressure angle α0 (Table 1)",
            unit: RAD, display: Some("deg"),
            limits: Limits::Open(0.0, std::f64::consts::FRAC_PI_4),
            aliases: [Alias { name: "pressure_angle_deg", unit: Some("deg") }],
        },
        bore_diameter_pinion: f64 = 30e-3 => {
            "Bore diameter of the pinion body (inertia and the fillet-foundation term of the potential-energy stiffness)",
            unit: M, display: Some("mm"), limits: Limits::NonNegative, aliases: [],
        },
        bore_diameter_gear: f64 = 45e-3 => {
            "Bore diameter of the gear body",
            unit: M, display: Some("mm"), limits: Limits::NonNegative, aliases: [],
        },
        youngs_modulus: f64 = 207e9 => {
            "Young's modulus E (Table 1)",
            unit: PA, display: Some("GPa"), limits: Limits::Positive, aliases: [],
        },
        poisson_ratio: f64 = 0.3 => {
            "Poisson ratio ν",
            unit: NONE, display: None, limits: Limits::Open(-1.0, 0.5), aliases: [],
        },
        density: f64 = 7850.0 => {
            "Density ρ of the gear bodies",
            unit: KG_PER_M3, display: None, limits: Limits::Positive, aliases: [],
        },
        mass_pinion: f64 = 0.0 => {
            "Pinion mass; 0 = disc between bore and pitch radius",
            unit: KG, display: None, limits: Limits::NonNegative, aliases: [],
        },
        mass_gear: f64 = 0.0 => {
            "Gear mass; 0 = disc between bore and pitch radius",
            unit: KG, display: None, limits: Limits::NonNegative, aliases: [],
        },
        inertia_pinion: f64 = 0.0 => {
            "Pinion polar moment of inertia; 0 = derived from the disc",
            unit: KG_M2, display: None, limits: Limits::NonNegative, aliases: [],
        },
        inertia_gear: f64 = 0.0 => {
            "Gear polar moment of inertia; 0 = derived from the disc",
            unit: KG_M2, display: None, limits: Limits::NonNegative, aliases: [],
        },
        bearing_stiffness_pinion_x: f64 = 1e8 => {
            "Pinion bearing stiffness in x",
            unit: N_PER_M, display: Some("N/um"), limits: Limits::Positive, aliases: [],
        },
        bearing_stiffness_pinion_y: f64 = 1e8 => {
            "Pinion bearing stiffness in y",
            unit: N_PER_M, display: Some("N/um"), limits: Limits::Positive, aliases: [],
        },
        bearing_stiffness_gear_x: f64 = 1e8 => {
            "Gear bearing stiffness in x",
            unit: N_PER_M, display: Some("N/um"), limits: Limits::Positive, aliases: [],
        },
        bearing_stiffness_gear_y: f64 = 1e8 => {
            "Gear bearing stiffness in y",
            unit: N_PER_M, display: Some("N/um"), limits: Limits::Positive, aliases: [],
        },
        bearing_damping_ratio: f64 = 0.02 => {
            "Bearing damping ratio ζ_b: c = 2 ζ_b √(k m) per direction",
            unit: NONE, display: None, limits: Limits::Closed(0.0, 10.0), aliases: [], tunable: true,
        },
        bearings_locked: bool = false => {
            "Lock the four bearing degrees of freedom (torsional-only model, fixed centre distance)",
            unit: NONE, display: None, limits: Limits::Any, aliases: [],
        },
        stiffness_model: StiffnessModel = StiffnessModel::PotentialEnergy => {
            "Mesh stiffness model",
            unit: NONE, display: None, limits: Limits::Any, aliases: [],
        },
        mesh_stiffness_mean: f64 = 0.0 => {
            "Mean mesh stiffness k̄ of the harmonic and constant models; 0 = mean of the potential-energy curve",
            unit: N_PER_M, display: Some("N/um"), limits: Limits::NonNegative, aliases: [],
        },
        mesh_stiffness_harmonic_ratio: f64 = 0.2 => {
            "Relative amplitude κ of the harmonic stiffness model",
            unit: NONE, display: None, limits: Limits::ClosedOpen(0.0, 1.0), aliases: [],
        },
        mesh_stiffness_single: f64 = 0.0 => {
            "Single-pair stiffness of the rectangular model; 0 = zone mean of the potential-energy curve",
            unit: N_PER_M, display: Some("N/um"), limits: Limits::NonNegative, aliases: [],
        },
        mesh_stiffness_double: f64 = 0.0 => {
            "Double-pair stiffness of the rectangular model; 0 = zone mean of the potential-energy curve",
            unit: N_PER_M, display: Some("N/um"), limits: Limits::NonNegative, aliases: [],
        },
        mesh_damping_ratio: f64 = 0.25 => {
            "Mesh damping ratio ξ_m: c_m = 2 ξ_m √(k̄ m_e) (Table 1)",
            unit: NONE, display: None, limits: Limits::Closed(0.0, 10.0), aliases: [], tunable: true,
        },
        backlash_model: BacklashModel = BacklashModel::Fixed => {
            "Backlash model",
            unit: NONE, display: None, limits: Limits::Any, aliases: [],
        },
        backlash_nominal: f64 = 1e-4 => {
            "Half backlash b0 along the line of action, at most one module (Table 1)",
            unit: M, display: Some("um"), limits: Limits::NonNegative,
            aliases: [Alias { name: "backlash", unit: None }], tunable: true,
        },
        transmission_error_amplitude: f64 = 10e-6 => {
            "Amplitude e_a of the static transmission error e(t) = e_a sin 2πφ (|e_a| at most one module)",
            unit: M, display: Some("um"), limits: Limits::Finite, aliases: [], tunable: true,
        },
        drive_mode: DriveMode = DriveMode::Speed => {
            "What drives the rotation: the pinion speed (paper) or the shaft torques",
            unit: NONE, display: None, limits: Limits::Any, aliases: [],
        },
    }

    /// Where the pair runs: the FMU's inputs, a sweep's variable.
    OperatingPoint in operating_point, Role::OperatingPoint => {
        pinion_speed: f64 = units::rpm_to_rad_s(1500.0) => {
            "Pinion speed Ω_p (nominal rotation; the mesh phase integrates it)",
            unit: RAD_S, display: Some("rpm"),
            limits: Limits::AbsAtMost(units::rpm_to_rad_s(1e6)),
            aliases: [Alias { name: "speed_rpm", unit: Some("rpm") }],
        },
        drive_torque: f64 = 10.0 => {
            "Drive torque T_p on the pinion",
            unit: N_M, display: None, limits: Limits::AbsBelow(MAX_TORQUE), aliases: [],
        },
        load_torque: Option<f64> = None => {
            "Load torque T_g on the gear; absent (`balanced`) = T_p r_bg / r_bp",
            unit: N_M, display: None, limits: Limits::AbsBelow(MAX_TORQUE), aliases: [],
        },
    }

    /// How accurately the equations are integrated.
    SolverSettings in solver, Role::Solver => {
        rel_tol: f64 = 1e-6 => {
            "Relative tolerance of the adaptive integrator",
            unit: NONE, display: None, limits: Limits::Closed(1e-14, 0.1), aliases: [],
        },
        abs_tol: f64 = 1e-9 => {
            "Absolute tolerance on displacements (angles scaled by the base radius, velocities by 2π times the lowest natural frequency)",
            unit: M, display: None, limits: Limits::Positive, aliases: [],
        },
        max_step: f64 = 0.0 => {
            "Largest integration step; 0 = automatic, per stiffness zone",
            unit: S, display: None, limits: Limits::NonNegative, aliases: [],
        },
        fixed_step: f64 = 0.0 => {
            "Fixed-step mode when > 0 (tolerances ignored except for event location)",
            unit: S, display: None, limits: Limits::NonNegative, aliases: [],
        },
        event_tol: f64 = 1e-12 => {
            "Tolerance on the time of a contact switch",
            unit: S, display: None, limits: Limits::Positive, aliases: [],
        },
        integrator: IntegratorChoice = IntegratorChoice::DormandPrince => {
            "Integrator",
            unit: NONE, display: None, limits: Limits::Any, aliases: [],
        },
    }

    /// Where a simulation starts.
    InitialConditions in initial, Role::Initial => {
        initial_state: InitialState = InitialState::Equilibrium => {
            "Initial state",
            unit: NONE, display: None, limits: Limits::Any, aliases: [],
        },
    }
}

impl OperatingPoint {
    /// The operating point with the balanced load torque T_g = T_p r_bg / r_bp (resolved
    /// from the geometry when the simulator is built, see [`Params::load_torque`]).
    pub fn balanced(pinion_speed: f64, drive_torque: f64) -> OperatingPoint {
        OperatingPoint {
            pinion_speed,
            drive_torque,
            load_torque: None,
        }
    }
}

/// All model parameters, SI units, by role.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Params {
    pub design: Design,
    pub operating_point: OperatingPoint,
    pub solver: SolverSettings,
    pub initial: InitialConditions,
}

/// The parameter called `name` (its one spelling, not a former one).
pub fn parameter(name: &str) -> Option<&'static Parameter> {
    PARAMETERS.iter().find(|p| p.name == name)
}

/// The parameter called `name` or formerly called `name` (then with that [`Alias`]).
pub(crate) fn parameter_or_alias(
    name: &str,
) -> Option<(&'static Parameter, Option<&'static Alias>)> {
    if let Some(p) = parameter(name) {
        return Some((p, None));
    }
    PARAMETERS.iter().find_map(|p| {
        p.aliases
            .iter()
            .find(|a| a.name == name)
            .map(|a| (p, Some(a)))
    })
}

/// The parameters in a flat map in table order (name → SI value; switches by name, an absent
/// load torque as `null`): the form of a parameter file, and what the summary JSON of a
/// sweep records.
impl serde::Serialize for Params {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = s.serialize_map(Some(PARAMETERS.len()))?;
        for p in PARAMETERS {
            match (p.get)(self) {
                Value::Real(x) => map.serialize_entry(p.name, &x)?,
                Value::Integer(i) => match p.choice_name(i) {
                    Some(name) => map.serialize_entry(p.name, name)?,
                    None => map.serialize_entry(p.name, &i)?,
                },
                Value::Boolean(b) => map.serialize_entry(p.name, &b)?,
                Value::Absent => map.serialize_entry(p.name, &())?,
            }
        }
        map.end()
    }
}

/// A number as messages print it: Rust's `{}` writes a float's whole fixed-point form
/// (309 digits for 1e308, 324 for 5e-324), so magnitudes of 1e6 and more or below 1e-4 are
/// written in exponent form (`1e308`, `-1e-6`), the rest as `{}` does. Both forms give the
/// shortest digits that read back to the same value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Compact(pub f64);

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

/// A parameter that is out of its allowed range, or a file that cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("parameter `{field}` = {value} is invalid: must be {allowed}")]
    OutOfRange {
        field: &'static str,
        value: String,
        allowed: String,
    },
    #[error("parameters are inconsistent: {0}")]
    Inconsistent(String),
    #[error(
        "parameter `{field}` is fixed for a run: after the start only the tunable parameters ({}) can change",
        tunable_names()
    )]
    Fixed { field: &'static str },
    #[error("cannot read parameter file {path}: {message}")]
    File { path: String, message: String },
}

/// The tunable parameters' names, for messages.
fn tunable_names() -> String {
    PARAMETERS
        .iter()
        .filter(|p| p.tunable)
        .map(|p| p.name)
        .collect::<Vec<_>>()
        .join(", ")
}

/// A value with its unit, as messages print it: `-1 m`, and in the display unit too where
/// there is one (`0.8726646259971648 rad (50 deg)`).
fn value_with_unit(p: &Parameter, v: Value) -> String {
    let text = p.value_text(v);
    match (v, p.unit) {
        (Value::Real(x), Some(u)) if x.is_finite() && p.display_unit.is_some() => {
            format!("{text} {} ({})", u.symbol, p.display_text(v))
        }
        (Value::Real(_), Some(u)) => format!("{text} {}", u.symbol),
        _ => text,
    }
}

/// Levenshtein distance between two short names (parameter names: a few dozen bytes, so
/// the quadratic table costs nothing; no crate needed for one function of ten lines).
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let substitution = diagonal + usize::from(ca != cb);
            diagonal = row[j + 1];
            row[j + 1] = substitution.min(row[j] + 1).min(row[j + 1] + 1);
        }
    }
    row[b.len()]
}

/// The parameter name closest to `name`, if it is close enough to be a typo.
/// A former name that is close counts for its parameter's current name.
pub(crate) fn suggest_field(name: &str) -> Option<&'static str> {
    let (best, distance) = PARAMETERS
        .iter()
        .flat_map(|p| {
            std::iter::once((p.name, edit_distance(name, p.name))).chain(
                p.aliases
                    .iter()
                    .map(|a| (p.name, edit_distance(name, a.name))),
            )
        })
        .min_by_key(|&(_, d)| d)?;
    (distance > 0 && distance <= (name.len() / 3).max(2)).then_some(best)
}

impl Params {
    /// Loads parameters from a `.toml` or `.json` file; missing fields take their defaults.
    /// Notes on former names are dropped; [`Params::from_file_with_notes`] returns them.
    pub fn from_file(path: &std::path::Path) -> Result<Params, ParamError> {
        Params::from_file_with_notes(path).map(|(p, _)| p)
    }

    /// The load torque T_g: the given one, or the balanced T_p r_bg / r_bp.
    pub fn load_torque(&self) -> Result<f64, ParamError> {
        let op = &self.operating_point;
        match op.load_torque {
            Some(t) => Ok(t),
            None => {
                let g = crate::geometry::Geometry::new(self)?;
                Ok(op.drive_torque * g.r_bg / g.r_bp)
            }
        }
    }

    /// Checks every parameter against its limits, then the conditions between parameters;
    /// the error names the first offending parameter and what it may be.
    pub fn validate(&self) -> Result<(), ParamError> {
        for p in PARAMETERS {
            let v = (p.get)(self);
            if !p.limits.allows(v) {
                return Err(ParamError::OutOfRange {
                    field: p.name,
                    value: value_with_unit(p, v),
                    allowed: p.allowed(),
                });
            }
        }
        let d = &self.design;
        let module = Compact(d.module);
        if d.backlash_nominal > d.module {
            return Err(ParamError::OutOfRange {
                field: "backlash_nominal",
                value: format!("{} m", Compact(d.backlash_nominal)),
                allowed: format!("at most one module ({module} m)"),
            });
        }
        if d.transmission_error_amplitude.abs() > d.module {
            return Err(ParamError::OutOfRange {
                field: "transmission_error_amplitude",
                value: format!("{} m", Compact(d.transmission_error_amplitude)),
                allowed: format!("at most one module in magnitude ({module} m)"),
            });
        }
        for (field, bore, teeth) in [
            (
                "bore_diameter_pinion",
                d.bore_diameter_pinion,
                d.teeth_pinion,
            ),
            ("bore_diameter_gear", d.bore_diameter_gear, d.teeth_gear),
        ] {
            let root = d.module * (teeth as f64 - 2.5);
            if bore >= root {
                return Err(ParamError::Inconsistent(format!(
                    "{field} = {} m reaches the root circle (diameter {} m)",
                    Compact(bore),
                    Compact(root)
                )));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
