//! The response variables of a sweep and the columns of a time series: every output of the
//! core's table ([`gearpair_core::OUTPUTS`]) by name, with its SI unit and the unit it is
//! displayed in. Resolved once to a plain accessor, so that sampling a variable costs a field
//! read, not a lookup.

use gearpair_core::outputs::OUTPUTS;
use gearpair_core::simulator::Outputs;
use std::sync::LazyLock;

pub use gearpair_core::outputs::{N_OUTPUTS as N_VARIABLES, values};

/// One output as a response variable.
#[derive(Debug, Clone, Copy)]
pub struct Variable {
    /// Field name of [`Outputs`].
    pub name: &'static str,
    /// SI unit as people read it; `-` for dimensionless values.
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

/// Every output (the contact state as its code 1 / 0 / −1), in the order of the table.
pub static VARIABLES: LazyLock<Vec<Variable>> = LazyLock::new(|| {
    OUTPUTS
        .iter()
        .map(|o| {
            let (display_unit, display_scale) = o.display();
            Variable {
                name: o.name,
                unit: o.unit.map_or("-", |u| u.symbol),
                display_unit,
                display_scale,
                get: o.get,
            }
        })
        .collect()
});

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
    fn variables_read_the_outputs_in_display_units_of_the_table() {
        let mut sim = Simulator::new(Params::default()).unwrap();
        sim.advance_to(1e-3).unwrap();
        let o = sim.outputs();
        assert_eq!(VARIABLES.len(), N_VARIABLES);
        for (v, x) in VARIABLES.iter().zip(values(&o)) {
            assert_eq!(v.get(&o).to_bits(), x.to_bits(), "{}", v.name);
        }
        let dte = variable("dte").unwrap();
        assert_eq!((dte.display_unit, dte.display_scale), ("µm", 1e6));
        assert_eq!(dte.get(&o), o.dte);
        assert_eq!(variable("mesh_phase").unwrap().unit, "-");
        assert!(variable("no_such_output").is_none());
    }
}
