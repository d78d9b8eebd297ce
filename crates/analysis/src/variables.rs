//! The response variables of a sweep: every field of [`Outputs`] by name, with its SI unit
//! and the unit it is displayed in. Resolved once to a plain accessor, so that sampling a
//! variable costs a field read, not a lookup.

use gearpair_core::simulator::Outputs;

/// One output field as a response variable.
#[derive(Debug, Clone, Copy)]
pub struct Variable {
    /// Field name of [`Outputs`].
    pub name: &'static str,
    /// SI unit.
    pub unit: &'static str,
    /// Display unit and the factor from SI to it (µm for lengths, mm/s for speeds…).
    pub display_unit: &'static str,
    pub display_scale: f64,
    get: fn(&Outputs) -> f64,
}

impl Variable {
    /// The value in SI units.
    #[inline]
    pub fn get(&self, o: &Outputs) -> f64 {
        (self.get)(o)
    }
}

macro_rules! variables {
    ($($field:ident : $unit:literal => $dunit:literal * $scale:literal),* $(,)?) => {
        /// Every numeric output (the contact state as its code 1 / 0 / −1).
        pub const VARIABLES: &[Variable] = &[
            $(Variable {
                name: stringify!($field),
                unit: $unit,
                display_unit: $dunit,
                display_scale: $scale,
                get: |o: &Outputs| o.$field as f64,
            },)*
            Variable {
                name: "contact",
                unit: "-",
                display_unit: "-",
                display_scale: 1.0,
                get: |o: &Outputs| o.contact.code() as f64,
            },
        ];

        /// Number of [`VARIABLES`].
        pub const N_VARIABLES: usize = [$(stringify!($field),)*].len() + 1;

        /// Every variable of `o`, in the order of [`VARIABLES`], read in one pass: what
        /// the file writers use per row instead of a call through each accessor.
        #[inline]
        pub fn values(o: &Outputs) -> [f64; N_VARIABLES] {
            [$(o.$field as f64,)* o.contact.code() as f64]
        }
    };
}

variables! {
    time: "s" => "s" * 1.0,
    mesh_force: "N" => "N" * 1.0,
    dte: "m" => "µm" * 1e6,
    dte_rate: "m/s" => "mm/s" * 1e3,
    x_p: "m" => "µm" * 1e6,
    y_p: "m" => "µm" * 1e6,
    theta_p: "rad" => "µrad" * 1e6,
    x_g: "m" => "µm" * 1e6,
    y_g: "m" => "µm" * 1e6,
    theta_g: "rad" => "µrad" * 1e6,
    vx_p: "m/s" => "mm/s" * 1e3,
    vy_p: "m/s" => "mm/s" * 1e3,
    omega_p: "rad/s" => "rad/s" * 1.0,
    vx_g: "m/s" => "mm/s" * 1e3,
    vy_g: "m/s" => "mm/s" * 1e3,
    omega_g: "rad/s" => "rad/s" * 1.0,
    backlash: "m" => "µm" * 1e6,
    backlash_rate: "m/s" => "mm/s" * 1e3,
    pressure_angle: "rad" => "deg" * 57.295_779_513_082_32,
    line_of_action_angle: "rad" => "deg" * 57.295_779_513_082_32,
    center_distance: "m" => "mm" * 1e3,
    mesh_stiffness: "N/m" => "N/µm" * 1e-6,
    mesh_phase: "-" => "-" * 1.0,
    contact_losses: "-" => "-" * 1.0,
    back_flank_impacts: "-" => "-" * 1.0,
    pinion_speed: "rad/s" => "rad/s" * 1.0,
    gear_speed: "rad/s" => "rad/s" * 1.0,
    torque_reaction: "N·m" => "N·m" * 1.0,
    bearing_force_px: "N" => "N" * 1.0,
    bearing_force_py: "N" => "N" * 1.0,
    bearing_force_gx: "N" => "N" * 1.0,
    bearing_force_gy: "N" => "N" * 1.0,
    bearing_force_p: "N" => "N" * 1.0,
    bearing_force_g: "N" => "N" * 1.0,
    energy_kinetic: "J" => "mJ" * 1e3,
    energy_elastic: "J" => "mJ" * 1e3,
    work_torques: "J" => "mJ" * 1e3,
    energy_dissipated: "J" => "mJ" * 1e3,
}

/// The variable called `name` (an [`Outputs`] field name).
pub fn variable(name: &str) -> Option<&'static Variable> {
    VARIABLES.iter().find(|v| v.name == name)
}

/// All variable names, for error messages.
pub fn variable_names() -> Vec<&'static str> {
    VARIABLES.iter().map(|v| v.name).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use gearpair_core::{Params, Simulator};

    #[test]
    fn every_output_field_is_a_variable_and_reads_the_right_field() {
        let mut sim = Simulator::new(Params::default()).unwrap();
        sim.advance_to(1e-3).unwrap();
        let o = sim.outputs();
        let json = serde_json::to_value(o).unwrap();
        let fields = json.as_object().unwrap();
        assert_eq!(
            fields.len(),
            VARIABLES.len(),
            "Outputs and VARIABLES differ"
        );
        for (name, value) in fields {
            let v = variable(name).unwrap_or_else(|| panic!("output `{name}` is no variable"));
            let expected = match value {
                serde_json::Value::Number(n) => n.as_f64().unwrap(),
                // The contact state serialises by name; the variable is its code.
                serde_json::Value::String(_) => o.contact.code() as f64,
                other => panic!("{name}: unexpected {other}"),
            };
            assert_eq!(v.get(&o), expected, "{name}");
        }
        let all = values(&o);
        for (v, x) in VARIABLES.iter().zip(all) {
            assert_eq!(v.get(&o).to_bits(), x.to_bits(), "{}", v.name);
        }
        assert!(variable("no_such_output").is_none());
        assert_eq!(variable("dte").unwrap().display_unit, "µm");
    }
}
