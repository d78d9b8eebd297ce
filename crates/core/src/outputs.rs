//! The one description of every output: the `outputs!` macro declares each field of
//! [`Outputs`] once — type, unit, display unit, description — and generates the struct, the
//! [`OUTPUTS`] table and [`values`]. The CLI's CSV columns and plot labels, the sweeps'
//! response variables, the FMU's output variables and the docs' tables all read the table.

use crate::model::Contact;
use crate::units::{self, Unit};

/// How an output travels: a real, a count (FMU Integer), or the contact state (FMU Integer
/// 1 / 0 / −1, a number in files).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    Real,
    Count,
    Contact,
}

/// The description of one output: a row of [`OUTPUTS`].
pub struct Output {
    /// The one spelling: field of [`Outputs`], CSV column, FMU variable.
    pub name: &'static str,
    pub kind: OutputKind,
    /// SI unit; `None` for dimensionless values, counts and the contact state.
    pub unit: Option<&'static Unit>,
    /// The display unit (a display unit of `unit`) it is usually shown in.
    pub display_unit: Option<&'static str>,
    pub description: &'static str,
    /// The value as a number (SI; counts and the contact code as floats).
    pub get: fn(&Outputs) -> f64,
}

impl std::fmt::Debug for Output {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Output")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

impl Output {
    /// Display unit symbol and the factor from SI to it; the SI unit (factor 1) when the
    /// output has no display unit, `("-", 1)` when it has no unit.
    pub fn display(&self) -> (&'static str, f64) {
        match (self.unit, self.display_unit) {
            (Some(u), Some(d)) => u
                .display_unit(d)
                .map_or((u.symbol, 1.0), |d| (d.symbol, d.factor)),
            (Some(u), None) => (u.symbol, 1.0),
            (None, _) => ("-", 1.0),
        }
    }
}

/// Conversion of an output field to a number.
pub(crate) trait OutputType {
    const KIND: OutputKind;
    fn as_f64(&self) -> f64;
}

impl OutputType for f64 {
    const KIND: OutputKind = OutputKind::Real;
    #[inline]
    fn as_f64(&self) -> f64 {
        *self
    }
}

impl OutputType for u64 {
    const KIND: OutputKind = OutputKind::Count;
    #[inline]
    fn as_f64(&self) -> f64 {
        *self as f64
    }
}

impl OutputType for Contact {
    const KIND: OutputKind = OutputKind::Contact;
    #[inline]
    fn as_f64(&self) -> f64 {
        self.code() as f64
    }
}

macro_rules! outputs {
    ($(
        $field:ident : $ty:ty => {
            $desc:literal,
            unit: $unit:expr,
            display: $display:expr $(,)?
        }
    ),+ $(,)?) => {
        /// Everything the model reports at the current time. SI units.
        #[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
        pub struct Outputs {
            $(#[doc = $desc] pub $field: $ty,)+
        }

        /// Every output, in the order of [`Outputs`].
        pub static OUTPUTS: &[Output] = &[$(
            Output {
                name: stringify!($field),
                kind: <$ty as OutputType>::KIND,
                unit: $unit,
                display_unit: $display,
                description: $desc,
                get: |o: &Outputs| OutputType::as_f64(&o.$field),
            },
        )+];

        /// Number of [`OUTPUTS`].
        pub const N_OUTPUTS: usize = [$(stringify!($field),)+].len();

        /// Every output of `o` as a number, in the order of [`OUTPUTS`], read in one pass:
        /// what the file writers use per row instead of a call through each accessor.
        #[inline]
        pub fn values(o: &Outputs) -> [f64; N_OUTPUTS] {
            [$(OutputType::as_f64(&o.$field),)+]
        }
    };
}

const NONE: Option<&Unit> = None;
const S: Option<&Unit> = Some(&units::SECOND);
const M: Option<&Unit> = Some(&units::METRE);
const M_S: Option<&Unit> = Some(&units::METRE_PER_SECOND);
const RAD: Option<&Unit> = Some(&units::RADIAN);
const RAD_S: Option<&Unit> = Some(&units::RADIAN_PER_SECOND);
const RAD_S2: Option<&Unit> = Some(&units::RADIAN_PER_SECOND2);
const N: Option<&Unit> = Some(&units::NEWTON);
const N_M: Option<&Unit> = Some(&units::NEWTON_METRE);
const N_PER_M: Option<&Unit> = Some(&units::NEWTON_PER_METRE);
const J: Option<&Unit> = Some(&units::JOULE);

outputs! {
    time: f64 => { "Simulated time", unit: S, display: None },
    mesh_force: f64 => {
        "Mesh force F_m along the line of action (positive on the drive flank)",
        unit: N, display: None,
    },
    dte: f64 => { "Dynamic transmission error δ", unit: M, display: Some("um") },
    dte_rate: f64 => {
        "Rate of the dynamic transmission error dδ/dt",
        unit: M_S, display: Some("mm/s"),
    },
    x_p: f64 => { "Pinion displacement along the line of centres", unit: M, display: Some("um") },
    y_p: f64 => {
        "Pinion displacement perpendicular to the line of centres",
        unit: M, display: Some("um"),
    },
    theta_p: f64 => {
        "Pinion rotation θ_p: vibratory, about the nominal rotation (speed-driven); total (torque-driven)",
        unit: RAD, display: Some("urad"),
    },
    x_g: f64 => { "Gear displacement along the line of centres", unit: M, display: Some("um") },
    y_g: f64 => {
        "Gear displacement perpendicular to the line of centres",
        unit: M, display: Some("um"),
    },
    theta_g: f64 => {
        "Gear rotation θ_g: vibratory, about the nominal rotation (speed-driven); total (torque-driven)",
        unit: RAD, display: Some("urad"),
    },
    vx_p: f64 => { "Pinion velocity in x", unit: M_S, display: Some("mm/s") },
    vy_p: f64 => { "Pinion velocity in y", unit: M_S, display: Some("mm/s") },
    omega_p: f64 => {
        "Pinion angular velocity dθ_p/dt: vibratory (speed-driven); total (torque-driven)",
        unit: RAD_S, display: None,
    },
    vx_g: f64 => { "Gear velocity in x", unit: M_S, display: Some("mm/s") },
    vy_g: f64 => { "Gear velocity in y", unit: M_S, display: Some("mm/s") },
    omega_g: f64 => {
        "Gear angular velocity dθ_g/dt: vibratory (speed-driven); total (torque-driven)",
        unit: RAD_S, display: None,
    },
    backlash: f64 => {
        "Half backlash b_t(t) along the line of action (time-varying models: b0 + L0 (inv α − inv α0))",
        unit: M, display: Some("um"),
    },
    backlash_rate: f64 => { "Rate of the half backlash", unit: M_S, display: Some("mm/s") },
    pressure_angle: f64 => {
        "Operating pressure angle α(t)",
        unit: RAD, display: Some("deg"),
    },
    line_of_action_angle: f64 => {
        "Line-of-action angle ψ used to project the mesh force",
        unit: RAD, display: Some("deg"),
    },
    center_distance: f64 => {
        "Operating centre distance a(t)",
        unit: M, display: Some("mm"),
    },
    mesh_stiffness: f64 => { "Mesh stiffness k_m(t)", unit: N_PER_M, display: Some("N/um") },
    mesh_phase: f64 => {
        "Mesh phase φ in [0, 1): fraction of a base pitch since a pair entered contact",
        unit: NONE, display: None,
    },
    contact: Contact => {
        "Contact state: 1 drive flank, 0 separated (inside the backlash), -1 back flank",
        unit: NONE, display: None,
    },
    contact_losses: u64 => {
        "Number of transitions from drive-flank contact to separation since the start",
        unit: NONE, display: None,
    },
    back_flank_impacts: u64 => {
        "Number of transitions into back-flank contact since the start",
        unit: NONE, display: None,
    },
    pinion_shaft_speed: f64 => {
        "Pinion shaft speed Ω_p + dθ_p/dt",
        unit: RAD_S, display: Some("rpm"),
    },
    gear_shaft_speed: f64 => {
        "Gear shaft speed Ω_p z_p / z_g + dθ_g/dt",
        unit: RAD_S, display: Some("rpm"),
    },
    pinion_shaft_angle: f64 => {
        "Pinion shaft angle since the start (the nominal or reference rotation plus θ_p)",
        unit: RAD, display: None,
    },
    gear_shaft_angle: f64 => {
        "Gear shaft angle since the start, positive in the gear's sense of rotation",
        unit: RAD, display: None,
    },
    pinion_shaft_acceleration: f64 => {
        "Pinion angular acceleration d²θ_p/dt²",
        unit: RAD_S2, display: None,
    },
    gear_shaft_acceleration: f64 => {
        "Gear angular acceleration d²θ_g/dt²",
        unit: RAD_S2, display: None,
    },
    pinion_mesh_torque: f64 => {
        "Torque of the mesh on the pinion, positive in its sense of rotation: −F_m ∂δ/∂θ_p (≈ −F_m r_bp)",
        unit: N_M, display: None,
    },
    gear_mesh_torque: f64 => {
        "Torque of the mesh on the gear, positive in its sense of rotation: F_m r_bg",
        unit: N_M, display: None,
    },
    torque_reaction: f64 => {
        "Torque of the mesh on the pinion shaft F_m r_bp (resists the drive torque)",
        unit: N_M, display: None,
    },
    bearing_force_px: f64 => {
        "Pinion bearing reaction force in x (spring + damper)",
        unit: N, display: None,
    },
    bearing_force_py: f64 => {
        "Pinion bearing reaction force in y (spring + damper)",
        unit: N, display: None,
    },
    bearing_force_gx: f64 => {
        "Gear bearing reaction force in x (spring + damper)",
        unit: N, display: None,
    },
    bearing_force_gy: f64 => {
        "Gear bearing reaction force in y (spring + damper)",
        unit: N, display: None,
    },
    bearing_force_p: f64 => {
        "Magnitude of the pinion bearing reaction force",
        unit: N, display: None,
    },
    bearing_force_g: f64 => {
        "Magnitude of the gear bearing reaction force",
        unit: N, display: None,
    },
    energy_kinetic: f64 => {
        "Kinetic energy: of the vibratory motion (speed-driven); of the whole motion (torque-driven)",
        unit: J, display: Some("mJ"),
    },
    energy_elastic: f64 => {
        "Elastic energy of bearings and mesh",
        unit: J, display: Some("mJ"),
    },
    work_torques: f64 => {
        "Work of the external torques since the start: on the vibratory motion (speed-driven); on the whole motion (torque-driven)",
        unit: J, display: Some("mJ"),
    },
    energy_dissipated: f64 => {
        "Energy dissipated by bearing and mesh damping since the start",
        unit: J, display: Some("mJ"),
    },
}

/// The output called `name`.
pub fn output(name: &str) -> Option<&'static Output> {
    OUTPUTS.iter().find(|o| o.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Params, Simulator};

    #[test]
    fn names_are_unique_and_differ_from_every_parameter() {
        let mut names = std::collections::BTreeSet::new();
        for o in OUTPUTS {
            assert!(names.insert(o.name), "{} twice", o.name);
            assert!(
                crate::params::parameter_or_alias(o.name).is_none() || o.name == "backlash",
                "output {} is also a parameter name",
                o.name
            );
            if let Some(d) = o.display_unit {
                assert!(
                    o.unit.and_then(|u| u.display_unit(d)).is_some(),
                    "{}",
                    o.name
                );
            }
        }
        assert_eq!(N_OUTPUTS, OUTPUTS.len());
    }

    #[test]
    fn every_row_reads_its_own_field() {
        let mut sim = Simulator::new(Params::default()).unwrap();
        sim.advance_to(1e-3).unwrap();
        let o = sim.outputs();
        let json = serde_json::to_value(o).unwrap();
        let fields = json.as_object().unwrap();
        assert_eq!(fields.len(), OUTPUTS.len());
        for (row, (name, value)) in OUTPUTS.iter().zip(fields) {
            assert_eq!(row.name, name);
            let expected = match value {
                serde_json::Value::Number(n) => n.as_f64().unwrap(),
                // The contact state serialises by name; the output is its code.
                serde_json::Value::String(_) => o.contact.code() as f64,
                other => panic!("{name}: unexpected {other}"),
            };
            assert_eq!((row.get)(&o), expected, "{name}");
        }
        for (row, x) in OUTPUTS.iter().zip(values(&o)) {
            assert_eq!((row.get)(&o).to_bits(), x.to_bits(), "{}", row.name);
        }
        assert_eq!(output("dte").unwrap().display(), ("µm", 1e6));
        assert!(output("no_such_output").is_none());
    }
}
