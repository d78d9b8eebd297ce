//! Derived quantities of a parameter set (masses, inertias, radii, contact ratio, mesh
//! stiffness, natural frequencies …) with units, for `gearpair params` and the docs. Kept
//! out of `model` so that `model` does not depend on `modal` (which linearises the model).

use crate::model::Model;
use crate::params::{ParamError, Params};
use serde::Serialize;
use std::f64::consts::PI;

/// One derived quantity, for `gearpair params` and the documentation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Quantity {
    pub name: String,
    pub value: f64,
    pub unit: String,
    pub description: String,
}

fn quantity(name: &str, value: f64, unit: &str, description: &str) -> Quantity {
    Quantity {
        name: name.into(),
        value,
        unit: unit.into(),
        description: description.into(),
    }
}

/// Every derived quantity of a parameter set, with units.
pub fn derived_quantities(params: &Params) -> Result<Vec<Quantity>, ParamError> {
    let m = Model::new(params)?;
    let g = &m.geom;
    let speed = params.operating_point.pinion_speed;
    let mut q = vec![
        quantity("pitch_radius_pinion", g.r_p, "m", "r_p = m z_p / 2"),
        quantity("pitch_radius_gear", g.r_g, "m", "r_g = m z_g / 2"),
        quantity("base_radius_pinion", g.r_bp, "m", "r_bp = r_p cos α0"),
        quantity("base_radius_gear", g.r_bg, "m", "r_bg = r_g cos α0"),
        quantity("tip_radius_pinion", g.r_ap, "m", "r_ap = r_p + m"),
        quantity("tip_radius_gear", g.r_ag, "m", "r_ag = r_g + m"),
        quantity("root_radius_pinion", g.r_fp, "m", "r_fp = r_p − 1.25 m"),
        quantity("root_radius_gear", g.r_fg, "m", "r_fg = r_g − 1.25 m"),
        quantity("center_distance_nominal", g.a0, "m", "a0 = r_p + r_g"),
        quantity("base_pitch", g.base_pitch, "m", "p_b = π m cos α0"),
        quantity(
            "contact_ratio",
            g.contact_ratio,
            "-",
            "transverse contact ratio ε",
        ),
        quantity(
            "backlash_lever",
            g.l0,
            "m",
            "L0 = r_bp + r_bg (paper eq. 2)",
        ),
        quantity("mass_pinion", m.mass_p, "kg", "pinion mass"),
        quantity("mass_gear", m.mass_g, "kg", "gear mass"),
        quantity(
            "inertia_pinion",
            m.inertia_p,
            "kg m^2",
            "pinion polar inertia",
        ),
        quantity("inertia_gear", m.inertia_g, "kg m^2", "gear polar inertia"),
        quantity(
            "mass_equivalent",
            m.mass_equivalent,
            "kg",
            "m_e = I_p I_g / (I_p r_bg² + I_g r_bp²)",
        ),
        quantity(
            "mesh_stiffness_mean",
            m.stiffness.mean(),
            "N/m",
            "k̄, mean over one mesh period",
        ),
        quantity(
            "mesh_damping",
            m.mesh_damping,
            "N s/m",
            "c_m = 2 ξ_m √(k̄ m_e)",
        ),
        quantity(
            "bearing_damping_pinion_x",
            m.bearing_c[0],
            "N s/m",
            "2 ζ_b √(k m_p)",
        ),
        quantity(
            "bearing_damping_pinion_y",
            m.bearing_c[1],
            "N s/m",
            "2 ζ_b √(k m_p)",
        ),
        quantity(
            "bearing_damping_gear_x",
            m.bearing_c[2],
            "N s/m",
            "2 ζ_b √(k m_g)",
        ),
        quantity(
            "bearing_damping_gear_y",
            m.bearing_c[3],
            "N s/m",
            "2 ζ_b √(k m_g)",
        ),
        quantity(
            "load_torque",
            m.default_load_torque(),
            "N m",
            "load torque on the gear (balanced unless given)",
        ),
        quantity(
            "static_mesh_force",
            params.operating_point.drive_torque / g.r_bp,
            "N",
            "T_p / r_bp",
        ),
        quantity(
            "static_dte",
            params.design.backlash_nominal
                + params.operating_point.drive_torque / g.r_bp / m.stiffness.mean(),
            "m",
            "δ = b0 + F/k̄ at equilibrium",
        ),
        quantity(
            "mesh_frequency",
            g.z_p * speed / (2.0 * PI),
            "Hz",
            "z_p Ω_p / 2π at pinion_speed",
        ),
    ];
    let modes = crate::modal::natural_modes(&m);
    for (i, mode) in modes.iter().enumerate() {
        q.push(quantity(
            &format!("natural_frequency_{}", i + 1),
            mode.frequency_hz,
            "Hz",
            "linearised, teeth in contact, mean stiffness, undamped (the backlash model's own equations about the static equilibrium)",
        ));
    }
    Ok(q)
}
