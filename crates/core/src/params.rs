//! Model parameters: one flat serde struct (so that a TOML/JSON file, the CLI and the FMU
//! variable table all name the same fields), its defaults and its validation.
//!
//! Defaults are the paper's Table 1 (27/41 teeth, module 2.5 mm, face width 10 mm,
//! E = 207 GPa, α0 = 20°, ξ_m = 0.25, b0 = 1e-4 m) plus documented assumptions for what the
//! paper leaves out (see `docs/model.md`, section "Parameters").
//!
//! Every quantity is SI (m, kg, s, N, rad) except the two angles that users type by hand,
//! which carry their unit in the name (`pressure_angle_deg`) or are converted at the edges.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// How the backlash b_t and the line-of-action angle ψ are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum BacklashModel {
    /// b_t = b0, ψ = α0 (paper, fixed backlash).
    #[default]
    Fixed,
    /// b_t = b0 + L0 (inv α(t) − inv α0), ψ = α(t) − β(t) (paper eqs. 1–3), with
    /// L0 = r_bp + r_bg, α(t) the operating pressure angle at the centre distance a(t) of the
    /// displaced centres and β(t) the tilt of their centre line.
    TimeVarying,
    /// Time-varying backlash with the consistent projection: δ uses only the y and θ
    /// components, ψ = α0. With the paper's full projection *and* b_t(a), a pure radial
    /// separation Δa widens the drive-side gap by ≈ 2 Δa sin α and leaves the back side
    /// unchanged; here b_t(a) acts through a radial force derived from the same elastic
    /// energy, which pushes the centres apart on either flank.
    TimeVaryingConsistent,
}

impl BacklashModel {
    pub const ALL: [BacklashModel; 3] = [
        BacklashModel::Fixed,
        BacklashModel::TimeVarying,
        BacklashModel::TimeVaryingConsistent,
    ];

    /// The integer code used by the FMU (`backlash_model`).
    pub fn code(self) -> i32 {
        match self {
            BacklashModel::Fixed => 0,
            BacklashModel::TimeVarying => 1,
            BacklashModel::TimeVaryingConsistent => 2,
        }
    }

    pub fn from_code(code: i32) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.code() == code)
    }

    pub fn name(self) -> &'static str {
        match self {
            BacklashModel::Fixed => "fixed",
            BacklashModel::TimeVarying => "time_varying",
            BacklashModel::TimeVaryingConsistent => "time_varying_consistent",
        }
    }

    /// Parses `fixed`, `time_varying`/`time-varying`, `time_varying_consistent`/`consistent`.
    pub fn parse(s: &str) -> Option<Self> {
        match s.trim().to_ascii_lowercase().replace('-', "_").as_str() {
            "fixed" => Some(BacklashModel::Fixed),
            "time_varying" | "tv" => Some(BacklashModel::TimeVarying),
            "time_varying_consistent" | "consistent" => Some(BacklashModel::TimeVaryingConsistent),
            _ => None,
        }
    }

    pub fn is_time_varying(self) -> bool {
        !matches!(self, BacklashModel::Fixed)
    }
}

/// How the mesh stiffness k_m varies over one mesh period.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum StiffnessModel {
    /// Potential-energy curve from the tooth geometry (default).
    #[default]
    PotentialEnergy,
    /// Rectangular wave: k_double over the double-contact fraction ε − 1, k_single elsewhere.
    Rectangular,
    /// k̄ (1 + κ cos 2πφ).
    Harmonic,
    /// k̄.
    Constant,
}

impl StiffnessModel {
    pub const ALL: [StiffnessModel; 4] = [
        StiffnessModel::PotentialEnergy,
        StiffnessModel::Rectangular,
        StiffnessModel::Harmonic,
        StiffnessModel::Constant,
    ];

    /// The integer code used by the FMU (`stiffness_model`).
    pub fn code(self) -> i32 {
        match self {
            StiffnessModel::PotentialEnergy => 0,
            StiffnessModel::Rectangular => 1,
            StiffnessModel::Harmonic => 2,
            StiffnessModel::Constant => 3,
        }
    }

    pub fn from_code(code: i32) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.code() == code)
    }

    pub fn name(self) -> &'static str {
        match self {
            StiffnessModel::PotentialEnergy => "potential_energy",
            StiffnessModel::Rectangular => "rectangular",
            StiffnessModel::Harmonic => "harmonic",
            StiffnessModel::Constant => "constant",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s.trim().to_ascii_lowercase().replace('-', "_").as_str() {
            "potential_energy" | "pe" => Some(StiffnessModel::PotentialEnergy),
            "rectangular" => Some(StiffnessModel::Rectangular),
            "harmonic" => Some(StiffnessModel::Harmonic),
            "constant" => Some(StiffnessModel::Constant),
            _ => None,
        }
    }
}

/// Where a simulation starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum InitialState {
    /// Static equilibrium of the loaded pair under the mean stiffness (teeth in contact,
    /// bearings deflected): short transients.
    #[default]
    Equilibrium,
    /// All displacements and velocities zero (teeth just touching is *not* implied: δ = −e(0)).
    Rest,
}

impl InitialState {
    pub fn code(self) -> i32 {
        match self {
            InitialState::Equilibrium => 0,
            InitialState::Rest => 1,
        }
    }
    pub fn from_code(code: i32) -> Option<Self> {
        match code {
            0 => Some(InitialState::Equilibrium),
            1 => Some(InitialState::Rest),
            _ => None,
        }
    }
}

/// All model parameters, SI units. Field names are the FMU parameter names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    // --- gear geometry (paper Table 1) ---
    /// Number of pinion teeth z_p.
    pub teeth_pinion: u32,
    /// Number of gear teeth z_g.
    pub teeth_gear: u32,
    /// Module m (m).
    pub module: f64,
    /// Face width b (m).
    pub face_width: f64,
    /// Nominal (generating) pressure angle α0 (deg).
    pub pressure_angle_deg: f64,
    /// Bore diameter of the pinion body (m; assumption, used for inertia and the fillet
    /// foundation term of the potential-energy stiffness).
    pub bore_diameter_pinion: f64,
    /// Bore diameter of the gear body (m; assumption).
    pub bore_diameter_gear: f64,

    // --- material (E from Table 1, the rest assumed: steel) ---
    /// Young's modulus E (Pa).
    pub youngs_modulus: f64,
    /// Poisson ratio ν (dimensionless).
    pub poisson_ratio: f64,
    /// Density ρ (kg/m³).
    pub density: f64,

    // --- bodies: 0 means "derive from the disc geometry" ---
    /// Pinion mass (kg); 0 = disc between bore and pitch radius.
    pub mass_pinion: f64,
    /// Gear mass (kg); 0 = derived.
    pub mass_gear: f64,
    /// Pinion polar moment of inertia (kg·m²); 0 = derived.
    pub inertia_pinion: f64,
    /// Gear polar moment of inertia (kg·m²); 0 = derived.
    pub inertia_gear: f64,

    // --- bearings (assumed) ---
    /// Pinion bearing stiffness in x (N/m).
    pub bearing_stiffness_pinion_x: f64,
    /// Pinion bearing stiffness in y (N/m).
    pub bearing_stiffness_pinion_y: f64,
    /// Gear bearing stiffness in x (N/m).
    pub bearing_stiffness_gear_x: f64,
    /// Gear bearing stiffness in y (N/m).
    pub bearing_stiffness_gear_y: f64,
    /// Bearing damping ratio ζ_b (dimensionless): c = 2 ζ_b √(k m) per direction.
    pub bearing_damping_ratio: f64,
    /// Lock the four bearing degrees of freedom (torsional-only model; centre distance fixed).
    pub bearings_locked: bool,

    // --- mesh ---
    /// Mesh stiffness model.
    pub stiffness_model: StiffnessModel,
    /// Mean mesh stiffness k̄ (N/m) for the harmonic and constant models; 0 = mean of the
    /// potential-energy curve.
    pub mesh_stiffness_mean: f64,
    /// Relative amplitude κ of the harmonic model (dimensionless).
    pub mesh_stiffness_harmonic_ratio: f64,
    /// Single-pair stiffness of the rectangular model (N/m); 0 = zone mean of the
    /// potential-energy curve.
    pub mesh_stiffness_single: f64,
    /// Double-pair stiffness of the rectangular model (N/m); 0 = zone mean of the
    /// potential-energy curve.
    pub mesh_stiffness_double: f64,
    /// Mesh damping ratio ξ_m (dimensionless; Table 1): c_m = 2 ξ_m √(k̄ m_e).
    pub mesh_damping_ratio: f64,

    // --- backlash ---
    /// Backlash model.
    pub backlash_model: BacklashModel,
    /// Half backlash b0 along the line of action (m; Table 1: 1e-4).
    pub backlash: f64,

    // --- excitation and operating point ---
    /// Amplitude e_a (m) of the static transmission error e(t) = e_a sin 2πφ.
    pub transmission_error_amplitude: f64,
    /// Drive torque on the pinion T_p (N·m).
    pub drive_torque: f64,
    /// Load torque on the gear T_g (N·m); `None` = balanced, T_p r_bg / r_bp.
    pub load_torque: Option<f64>,
    /// Pinion speed (rpm; default operating point, the FMU input `speed_in` overrides it).
    pub speed_rpm: f64,
    /// Where the simulation starts.
    pub initial_state: InitialState,

    // --- solver ---
    /// Relative tolerance of the adaptive integrator (dimensionless).
    pub rel_tol: f64,
    /// Absolute tolerance on displacements (m; angles are scaled by the base radius,
    /// velocities by 2π times the lowest natural frequency).
    pub abs_tol: f64,
    /// Largest step (s); 0 = automatic, per stiffness zone (0.35–0.45 of the zone's shortest
    /// natural period, from the damping of its stiffest modes, see docs/model.md §8).
    pub max_step: f64,
    /// Fixed step mode (s): when > 0 every step has this length (tolerances ignored except
    /// for event location); for convergence studies.
    pub fixed_step: f64,
    /// Tolerance on the time of a contact switch (s).
    pub event_tol: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            teeth_pinion: 27,
            teeth_gear: 41,
            module: 2.5e-3,
            face_width: 10e-3,
            pressure_angle_deg: 20.0,
            bore_diameter_pinion: 30e-3,
            bore_diameter_gear: 45e-3,
            youngs_modulus: 207e9,
            poisson_ratio: 0.3,
            density: 7850.0,
            mass_pinion: 0.0,
            mass_gear: 0.0,
            inertia_pinion: 0.0,
            inertia_gear: 0.0,
            bearing_stiffness_pinion_x: 1e8,
            bearing_stiffness_pinion_y: 1e8,
            bearing_stiffness_gear_x: 1e8,
            bearing_stiffness_gear_y: 1e8,
            bearing_damping_ratio: 0.02,
            bearings_locked: false,
            stiffness_model: StiffnessModel::PotentialEnergy,
            mesh_stiffness_mean: 0.0,
            mesh_stiffness_harmonic_ratio: 0.2,
            mesh_stiffness_single: 0.0,
            mesh_stiffness_double: 0.0,
            mesh_damping_ratio: 0.25,
            backlash_model: BacklashModel::Fixed,
            backlash: 1e-4,
            transmission_error_amplitude: 10e-6,
            drive_torque: 10.0,
            load_torque: None,
            speed_rpm: 1500.0,
            initial_state: InitialState::Equilibrium,
            rel_tol: 1e-6,
            abs_tol: 1e-9,
            max_step: 0.0,
            fixed_step: 0.0,
            event_tol: 1e-12,
        }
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
        allowed: &'static str,
    },
    #[error("parameters are inconsistent: {0}")]
    Inconsistent(String),
    #[error("cannot read parameter file {path}: {message}")]
    File { path: String, message: String },
}

fn check(
    field: &'static str,
    value: f64,
    ok: bool,
    allowed: &'static str,
) -> Result<(), ParamError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(ParamError::OutOfRange {
            field,
            value: Compact(value).to_string(),
            allowed,
        })
    }
}

fn positive(field: &'static str, v: f64) -> Result<(), ParamError> {
    check(field, v, v > 0.0, "finite and > 0")
}

fn non_negative(field: &'static str, v: f64) -> Result<(), ParamError> {
    check(field, v, v >= 0.0, "finite and >= 0")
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

/// The field of [`Params`] closest to `name`, if it is close enough to be a typo.
pub fn suggest_field(name: &str) -> Option<String> {
    let fields = serde_json::to_value(Params::default()).ok()?;
    let (best, distance) = fields
        .as_object()?
        .keys()
        .map(|k| (k, edit_distance(name, k)))
        .min_by_key(|&(_, d)| d)?;
    (distance > 0 && distance <= (name.len() / 3).max(2)).then(|| best.clone())
}

/// A parser's "unknown field `x`" message with "did you mean `y`?" appended when a field
/// is close.
fn with_suggestion(message: String) -> String {
    let Some(rest) = message.split("unknown field `").nth(1) else {
        return message;
    };
    let Some(name) = rest.split('`').next() else {
        return message;
    };
    match suggest_field(name) {
        Some(field) => format!("{} (did you mean `{field}`?)", message.trim_end()),
        None => message,
    }
}

impl Params {
    /// Loads parameters from a `.toml` or `.json` file; missing fields take their defaults.
    pub fn from_file(path: &Path) -> Result<Params, ParamError> {
        let file_err = |message: String| ParamError::File {
            path: path.display().to_string(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| file_err(e.to_string()))?;
        let is_json = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"));
        let params: Params = if is_json {
            serde_json::from_str(&text).map_err(|e| file_err(with_suggestion(e.to_string())))?
        } else {
            toml::from_str(&text).map_err(|e| file_err(with_suggestion(e.to_string())))?
        };
        params.validate()?;
        Ok(params)
    }

    /// α0 (rad).
    pub fn pressure_angle(&self) -> f64 {
        self.pressure_angle_deg.to_radians()
    }

    /// Checks every field; the error names the first offending field and its allowed range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let teeth = |field: &'static str, z: u32| {
            if (5..=10_000).contains(&z) {
                Ok(())
            } else {
                Err(ParamError::OutOfRange {
                    field,
                    value: z.to_string(),
                    allowed: "an integer in [5, 10000]",
                })
            }
        };
        teeth("teeth_pinion", self.teeth_pinion)?;
        teeth("teeth_gear", self.teeth_gear)?;
        positive("module", self.module)?;
        positive("face_width", self.face_width)?;
        check(
            "pressure_angle_deg",
            self.pressure_angle_deg,
            self.pressure_angle_deg > 0.0 && self.pressure_angle_deg < 45.0,
            "in (0, 45) degrees",
        )?;
        non_negative("bore_diameter_pinion", self.bore_diameter_pinion)?;
        non_negative("bore_diameter_gear", self.bore_diameter_gear)?;
        positive("youngs_modulus", self.youngs_modulus)?;
        check(
            "poisson_ratio",
            self.poisson_ratio,
            self.poisson_ratio > -1.0 && self.poisson_ratio < 0.5,
            "in (-1, 0.5)",
        )?;
        positive("density", self.density)?;
        non_negative("mass_pinion", self.mass_pinion)?;
        non_negative("mass_gear", self.mass_gear)?;
        non_negative("inertia_pinion", self.inertia_pinion)?;
        non_negative("inertia_gear", self.inertia_gear)?;
        positive(
            "bearing_stiffness_pinion_x",
            self.bearing_stiffness_pinion_x,
        )?;
        positive(
            "bearing_stiffness_pinion_y",
            self.bearing_stiffness_pinion_y,
        )?;
        positive("bearing_stiffness_gear_x", self.bearing_stiffness_gear_x)?;
        positive("bearing_stiffness_gear_y", self.bearing_stiffness_gear_y)?;
        check(
            "bearing_damping_ratio",
            self.bearing_damping_ratio,
            (0.0..=10.0).contains(&self.bearing_damping_ratio),
            "in [0, 10]",
        )?;
        non_negative("mesh_stiffness_mean", self.mesh_stiffness_mean)?;
        check(
            "mesh_stiffness_harmonic_ratio",
            self.mesh_stiffness_harmonic_ratio,
            (0.0..1.0).contains(&self.mesh_stiffness_harmonic_ratio),
            "in [0, 1)",
        )?;
        non_negative("mesh_stiffness_single", self.mesh_stiffness_single)?;
        non_negative("mesh_stiffness_double", self.mesh_stiffness_double)?;
        check(
            "mesh_damping_ratio",
            self.mesh_damping_ratio,
            (0.0..=10.0).contains(&self.mesh_damping_ratio),
            "in [0, 10]",
        )?;
        check(
            "backlash",
            self.backlash,
            (0.0..=self.module).contains(&self.backlash),
            "finite, >= 0 and at most one module",
        )?;
        check(
            "transmission_error_amplitude",
            self.transmission_error_amplitude,
            self.transmission_error_amplitude.abs() <= self.module,
            "finite with |e_a| at most one module",
        )?;
        check(
            "drive_torque",
            self.drive_torque,
            self.drive_torque.abs() < 1e7,
            "finite, |T_p| < 1e7 N·m",
        )?;
        if let Some(t) = self.load_torque {
            check("load_torque", t, t.abs() < 1e7, "finite, |T_g| < 1e7 N·m")?;
        }
        check(
            "speed_rpm",
            self.speed_rpm,
            self.speed_rpm.abs() <= 1e6,
            "finite, |n| <= 1e6 rpm",
        )?;
        check(
            "rel_tol",
            self.rel_tol,
            self.rel_tol >= 1e-14 && self.rel_tol <= 1e-1,
            "in [1e-14, 0.1]",
        )?;
        positive("abs_tol", self.abs_tol)?;
        non_negative("max_step", self.max_step)?;
        non_negative("fixed_step", self.fixed_step)?;
        positive("event_tol", self.event_tol)?;
        if self.bore_diameter_pinion >= self.module * (self.teeth_pinion as f64 - 2.5) {
            return Err(ParamError::Inconsistent(format!(
                "bore_diameter_pinion = {} m reaches the root circle (diameter {} m)",
                Compact(self.bore_diameter_pinion),
                Compact(self.module * (self.teeth_pinion as f64 - 2.5))
            )));
        }
        if self.bore_diameter_gear >= self.module * (self.teeth_gear as f64 - 2.5) {
            return Err(ParamError::Inconsistent(format!(
                "bore_diameter_gear = {} m reaches the root circle (diameter {} m)",
                Compact(self.bore_diameter_gear),
                Compact(self.module * (self.teeth_gear as f64 - 2.5))
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        Params::default().validate().unwrap();
    }

    #[test]
    fn bad_values_name_the_field() {
        type Mutation = Box<dyn Fn(&mut Params)>;
        let cases: Vec<(Mutation, &str)> = vec![
            (Box::new(|p| p.teeth_pinion = 0), "teeth_pinion"),
            (Box::new(|p| p.module = -1.0), "module"),
            (Box::new(|p| p.face_width = 0.0), "face_width"),
            (Box::new(|p| p.youngs_modulus = f64::NAN), "youngs_modulus"),
            (
                Box::new(|p| p.pressure_angle_deg = 45.0),
                "pressure_angle_deg",
            ),
            (
                Box::new(|p| p.pressure_angle_deg = 0.0),
                "pressure_angle_deg",
            ),
            (Box::new(|p| p.backlash = -1e-6), "backlash"),
            (
                Box::new(|p| p.mesh_damping_ratio = -0.1),
                "mesh_damping_ratio",
            ),
            (
                Box::new(|p| p.bearing_stiffness_gear_y = 0.0),
                "bearing_stiffness_gear_y",
            ),
            (Box::new(|p| p.drive_torque = f64::INFINITY), "drive_torque"),
            (Box::new(|p| p.load_torque = Some(f64::NAN)), "load_torque"),
        ];
        for (mutate, field) in cases {
            let mut p = Params::default();
            mutate(&mut p);
            let err = p.validate().unwrap_err();
            assert!(err.to_string().contains(field), "{err} should name {field}");
        }
    }

    #[test]
    fn toml_and_json_files_load_with_defaults_for_missing_fields() {
        let dir = tempfile::tempdir().unwrap();
        let toml_path = dir.path().join("p.toml");
        std::fs::write(
            &toml_path,
            "backlash_model = \"time_varying\"\ndrive_torque = 20.0\n",
        )
        .unwrap();
        let p = Params::from_file(&toml_path).unwrap();
        assert_eq!(p.backlash_model, BacklashModel::TimeVarying);
        assert_eq!(p.drive_torque, 20.0);
        assert_eq!(p.teeth_pinion, 27);

        let json_path = dir.path().join("p.json");
        std::fs::write(
            &json_path,
            r#"{"backlash": 5e-5, "stiffness_model": "constant"}"#,
        )
        .unwrap();
        let p = Params::from_file(&json_path).unwrap();
        assert_eq!(p.backlash, 5e-5);
        assert_eq!(p.stiffness_model, StiffnessModel::Constant);

        std::fs::write(&toml_path, "backlash = -1.0\n").unwrap();
        assert!(
            Params::from_file(&toml_path)
                .unwrap_err()
                .to_string()
                .contains("backlash")
        );
        // A misspelt field is refused with the closest real one named, in both formats.
        std::fs::write(&toml_path, "mesh_damping_ration = 0.3\n").unwrap();
        let err = Params::from_file(&toml_path).unwrap_err().to_string();
        assert!(err.contains("did you mean `mesh_damping_ratio`?"), "{err}");
        std::fs::write(&json_path, r#"{"teeth_pinon": 30}"#).unwrap();
        let err = Params::from_file(&json_path).unwrap_err().to_string();
        assert!(err.contains("did you mean `teeth_pinion`?"), "{err}");
        // Nothing close: no suggestion.
        assert_eq!(suggest_field("colour_of_the_gearbox"), None);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        std::fs::write(&toml_path, "no_such_field = 1.0\n").unwrap();
        assert!(
            Params::from_file(&toml_path)
                .unwrap_err()
                .to_string()
                .contains("no_such_field")
        );
    }
}
