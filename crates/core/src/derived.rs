//! Derived quantities of a parameter set (masses, inertias, radii, contact ratio, mesh
//! stiffness, natural frequencies …) with units, for `gearpair params` and the docs. Kept
//! out of `model` so that `model` does not depend on `modal` (which linearises the model).

use crate::model::Model;
use crate::params::{ParamError, Params};
use crate::units::{self, Unit};
use serde::Serialize;
use std::f64::consts::PI;

/// The description of one derived quantity: a row of [`DERIVED`].
#[derive(Debug)]
pub struct Derived {
    /// The one spelling: `gearpair params`, the FMU's calculated parameter. Where a
    /// parameter of the same meaning takes 0 for "derive it" (`mass_pinion`, …), the derived
    /// quantity is the value in use, `…_used`.
    pub name: &'static str,
    /// SI unit; `None` for dimensionless values.
    pub unit: Option<&'static Unit>,
    pub description: &'static str,
    /// Depends on a tunable parameter ([`crate::Parameter::tunable`]), so may change
    /// during a run (the FMU's `tunable` calculated parameters).
    pub tunable: bool,
}

/// One derived quantity with its value, for `gearpair params` and the documentation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Quantity {
    pub name: String,
    pub value: f64,
    pub unit: String,
    pub description: String,
}

/// The number of natural frequencies reported ([`DERIVED`] has a row for each; a model with
/// fewer modes, e.g. with locked bearings, reports 0 for the rest).
pub const NATURAL_FREQUENCIES: usize = 5;

macro_rules! derived_table {
    ($($name:literal, $unit:expr, $description:literal $(, $tunable:ident)?;)*) => {
        /// Every derived quantity, in the order of [`derived_values`].
        pub static DERIVED: &[Derived] = &[
            $(Derived {
                name: $name,
                unit: $unit,
                description: $description,
                tunable: false $(|| derived_table!(@$tunable))?,
            },)*
        ];
    };
    (@tunable) => {
        true
    };
}

const M: Option<&Unit> = Some(&units::METRE);
const KG: Option<&Unit> = Some(&units::KILOGRAM);
const KG_M2: Option<&Unit> = Some(&units::KILOGRAM_METRE2);
const N_PER_M: Option<&Unit> = Some(&units::NEWTON_PER_METRE);
const N_S_PER_M: Option<&Unit> = Some(&units::NEWTON_SECOND_PER_METRE);
const N_M: Option<&Unit> = Some(&units::NEWTON_METRE);
const N: Option<&Unit> = Some(&units::NEWTON);
const HZ: Option<&Unit> = Some(&units::HERTZ);

derived_table! {
    "pitch_radius_pinion", M, "r_p = m z_p / 2";
    "pitch_radius_gear", M, "r_g = m z_g / 2";
    "base_radius_pinion", M, "r_bp = r_p cos α0";
    "base_radius_gear", M, "r_bg = r_g cos α0";
    "tip_radius_pinion", M, "r_ap = r_p + m";
    "tip_radius_gear", M, "r_ag = r_g + m";
    "root_radius_pinion", M, "r_fp = r_p − 1.25 m";
    "root_radius_gear", M, "r_fg = r_g − 1.25 m";
    "center_distance_nominal", M, "a0 = r_p + r_g";
    "base_pitch", M, "p_b = π m cos α0";
    "contact_ratio", None, "transverse contact ratio ε";
    "backlash_lever", M, "L0 = r_bp + r_bg (paper eq. 2)";
    "mass_pinion_used", KG, "pinion mass in use: mass_pinion, or the steel disc's when 0";
    "mass_gear_used", KG, "gear mass in use: mass_gear, or the disc's when 0";
    "inertia_pinion_used", KG_M2, "pinion polar inertia in use: inertia_pinion, or the disc's when 0";
    "inertia_gear_used", KG_M2, "gear polar inertia in use: inertia_gear, or the disc's when 0";
    "mass_equivalent", KG, "m_e = I_p I_g / (I_p r_bg² + I_g r_bp²)";
    "mesh_stiffness_mean_used", N_PER_M, "k̄, mean over one mesh period, of the selected stiffness model";
    "mesh_stiffness_single_pair", N_PER_M, "mean stiffness of the single-contact zone [ε − 1, 1) of a mesh period";
    "mesh_stiffness_double_pair", N_PER_M, "mean stiffness of the double-contact zone [0, ε − 1) of a mesh period";
    "mesh_damping", N_S_PER_M, "c_m = 2 ξ_m √(k̄ m_e)", tunable;
    "bearing_damping_pinion_x", N_S_PER_M, "2 ζ_b √(k m_p)", tunable;
    "bearing_damping_pinion_y", N_S_PER_M, "2 ζ_b √(k m_p)", tunable;
    "bearing_damping_gear_x", N_S_PER_M, "2 ζ_b √(k m_g)", tunable;
    "bearing_damping_gear_y", N_S_PER_M, "2 ζ_b √(k m_g)", tunable;
    "load_torque_balanced", N_M, "T_p r_bg / r_bp: the load torque that balances drive_torque";
    "load_torque_used", N_M, "load torque on the gear at the start (load_torque, or the balanced one)";
    "static_mesh_force", N, "T_p / r_bp";
    "static_dte", M, "δ = b0 + F/k̄ at equilibrium", tunable;
    "mesh_frequency", HZ, "z_p Ω_p / 2π at pinion_speed";
    "natural_frequency_1", HZ, "lowest natural frequency: linearised, teeth in contact, mean stiffness, undamped (the backlash model's own equations about the static equilibrium)";
    "natural_frequency_2", HZ, "second natural frequency (as natural_frequency_1; 0 if the model has fewer modes)";
    "natural_frequency_3", HZ, "third natural frequency (as natural_frequency_1; 0 if the model has fewer modes)";
    "natural_frequency_4", HZ, "fourth natural frequency (as natural_frequency_1; 0 if the model has fewer modes)";
    "natural_frequency_5", HZ, "fifth natural frequency (as natural_frequency_1; 0 if the model has fewer modes)";
}

/// The value of every row of [`DERIVED`] for a parameter set, in its order.
pub fn derived_values(params: &Params) -> Result<Vec<f64>, ParamError> {
    let m = Model::new(params)?;
    let g = &m.geom;
    let speed = params.operating_point.pinion_speed;
    let drive = params.operating_point.drive_torque;
    let mut v = vec![
        g.r_p,
        g.r_g,
        g.r_bp,
        g.r_bg,
        g.r_ap,
        g.r_ag,
        g.r_fp,
        g.r_fg,
        g.a0,
        g.base_pitch,
        g.contact_ratio,
        g.l0,
        m.mass_p,
        m.mass_g,
        m.inertia_p,
        m.inertia_g,
        m.mass_equivalent,
        m.stiffness.mean(),
        m.stiffness.single_zone_mean(),
        m.stiffness.double_zone_mean(),
        m.mesh_damping,
        m.bearing_c[0],
        m.bearing_c[1],
        m.bearing_c[2],
        m.bearing_c[3],
        m.balanced_load_torque(drive),
        m.default_load_torque(),
        drive / g.r_bp,
        params.design.backlash_nominal + drive / g.r_bp / m.stiffness.mean(),
        g.z_p * speed / (2.0 * PI),
    ];
    let modes = crate::modal::natural_modes(&m);
    v.extend((0..NATURAL_FREQUENCIES).map(|i| modes.get(i).map_or(0.0, |mode| mode.frequency_hz)));
    debug_assert_eq!(v.len(), DERIVED.len());
    Ok(v)
}

/// Every derived quantity of a parameter set, with units (`gearpair params`).
pub fn derived_quantities(params: &Params) -> Result<Vec<Quantity>, ParamError> {
    Ok(DERIVED
        .iter()
        .zip(derived_values(params)?)
        .map(|(d, value)| Quantity {
            name: d.name.into(),
            value,
            unit: d.unit.map_or("-", |u| u.symbol).into(),
            description: d.description.into(),
        })
        .collect())
}
