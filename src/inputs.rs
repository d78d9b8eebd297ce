//! Units and one-line descriptions of every `Params` field, for `gearpair params`.
//! A test fails when a field of `Params` has no entry here (or an entry names no field),
//! so the listing cannot silently fall behind the struct.

/// (field, unit, description). Units as printed; "-" = dimensionless, "" = a switch.
pub const INPUTS: &[(&str, &str, &str)] = &[
    ("teeth_pinion", "-", "number of pinion teeth z_p"),
    ("teeth_gear", "-", "number of gear teeth z_g"),
    ("module", "m", "module m"),
    ("face_width", "m", "face width b"),
    ("pressure_angle_deg", "deg", "nominal pressure angle α0"),
    (
        "bore_diameter_pinion",
        "m",
        "bore diameter of the pinion body",
    ),
    ("bore_diameter_gear", "m", "bore diameter of the gear body"),
    ("youngs_modulus", "Pa", "Young's modulus E"),
    ("poisson_ratio", "-", "Poisson ratio ν"),
    ("density", "kg/m³", "density ρ"),
    (
        "mass_pinion",
        "kg",
        "pinion mass (0 = disc between bore and pitch radius)",
    ),
    ("mass_gear", "kg", "gear mass (0 = derived)"),
    (
        "inertia_pinion",
        "kg·m²",
        "pinion polar moment of inertia (0 = derived)",
    ),
    (
        "inertia_gear",
        "kg·m²",
        "gear polar moment of inertia (0 = derived)",
    ),
    (
        "bearing_stiffness_pinion_x",
        "N/m",
        "pinion bearing stiffness in x",
    ),
    (
        "bearing_stiffness_pinion_y",
        "N/m",
        "pinion bearing stiffness in y",
    ),
    (
        "bearing_stiffness_gear_x",
        "N/m",
        "gear bearing stiffness in x",
    ),
    (
        "bearing_stiffness_gear_y",
        "N/m",
        "gear bearing stiffness in y",
    ),
    ("bearing_damping_ratio", "-", "bearing damping ratio ζ_b"),
    (
        "bearings_locked",
        "",
        "lock the four bearing degrees of freedom",
    ),
    ("stiffness_model", "", "mesh stiffness model"),
    (
        "mesh_stiffness_mean",
        "N/m",
        "mean mesh stiffness for harmonic/constant (0 = potential-energy mean)",
    ),
    (
        "mesh_stiffness_harmonic_ratio",
        "-",
        "relative amplitude κ of the harmonic model",
    ),
    (
        "mesh_stiffness_single",
        "N/m",
        "single-pair stiffness of the rectangular model (0 = derived)",
    ),
    (
        "mesh_stiffness_double",
        "N/m",
        "double-pair stiffness of the rectangular model (0 = derived)",
    ),
    ("mesh_damping_ratio", "-", "mesh damping ratio ξ_m"),
    ("backlash_model", "", "backlash model"),
    ("backlash", "m", "half backlash b0 along the line of action"),
    (
        "transmission_error_amplitude",
        "m",
        "amplitude e_a of the static transmission error",
    ),
    ("drive_torque", "N·m", "drive torque on the pinion T_p"),
    (
        "load_torque",
        "N·m",
        "load torque on the gear T_g (none = balanced, T_p r_bg / r_bp)",
    ),
    ("speed_rpm", "rpm", "pinion speed"),
    ("initial_state", "", "where the simulation starts"),
    ("rel_tol", "-", "relative tolerance of the integrator"),
    ("abs_tol", "m", "absolute tolerance on displacements"),
    ("max_step", "s", "largest step (0 = automatic)"),
    ("fixed_step", "s", "fixed step length (0 = adaptive)"),
    (
        "event_tol",
        "s",
        "tolerance on the time of a contact switch",
    ),
];

/// Unit and description of a `Params` field.
pub fn describe(name: &str) -> Option<(&'static str, &'static str)> {
    INPUTS
        .iter()
        .find(|(n, _, _)| *n == name)
        .map(|&(_, u, d)| (u, d))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_params_field_is_described_and_nothing_else() {
        let json = serde_json::to_value(gearpair_core::Params::default()).unwrap();
        let names: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        for n in &names {
            assert!(
                describe(n).is_some(),
                "Params field `{n}` has no unit/description"
            );
        }
        for (n, _, _) in INPUTS {
            assert!(
                names.contains(n),
                "INPUTS names `{n}`, which is not a Params field"
            );
        }
    }
}
