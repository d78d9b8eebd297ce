//! The FMU's documentation page and the interface table of `docs/fmu.md`, written by the
//! FMI layer from this model's description.

use fmi_layer::docs as layer;

/// The model's paragraphs on the documentation page.
pub(crate) const SUMMARY: &[&str] = &[
    "SpurGearPair simulates a spur gear pair (pinion and gear) with six degrees of freedom: \
     the bending displacements x, y of both bodies on their bearings and their rotations. \
     The teeth mesh through a time-varying mesh stiffness k_m(t) (potential-energy curve by \
     default), mesh damping, a static transmission error e(t) and a backlash nonlinearity: \
     the mesh force is zero while the dynamic transmission error |delta| is within the half \
     backlash b_t, so teeth can separate and impact on the drive or the back flank.",
    "The backlash is fixed (backlash_model = 0) or time-varying (1, 2): b_t = b0 + L0 \
     (inv alpha(t) - inv alpha0), where the operating pressure angle alpha(t) follows from the \
     centre distance a(t) changed by the bearing displacements.",
    "Inputs: pinion_speed is the nominal pinion speed. It is kinematic: the rotations theta_p, \
     theta_g are vibratory rotations about the nominal rotation that pinion_speed sets, and the \
     mesh phase integrates pinion_speed, so a speed that changes during a run keeps the phase \
     continuous; a change of speed applies no inertial torque. drive_torque and load_torque act \
     on the pinion and the gear; when load_torque differs from the balanced value \
     drive_torque r_bg / r_bp the difference accelerates the rigid-body (torsional) mode at \
     (T_p/r_bp - T_g/r_bg) / (I_p/r_bp^2 + I_g/r_bg^2) along the line of action: theta_p and \
     theta_g drift together and omega_p, omega_g, pinion_shaft_speed and gear_shaft_speed change. There is \
     no speed controller inside the FMU.",
    "Co-Simulation: every fmi2DoStep integrates exactly to t + h with an adaptive integrator \
     that locates contact switches, so results do not depend on the communication step. \
     Parameters are fixed (set them before fmi2ExitInitializationMode). The FMU state can be \
     saved, restored and serialised. All values are SI; display units (rpm, mm, um, deg) are \
     declared in the model description.",
];

pub use fmi_layer::docs::{TABLE_BEGIN, TABLE_END};

/// The FMU's `documentation/index.html`.
pub fn index_html() -> String {
    layer::index_html(crate::variables::info())
}

/// `documentation/index.html` of `SpurGearPair-fmi3.fmu`.
pub fn index_html3() -> String {
    fmi_layer::fmi3::docs::index_html(crate::model3::fmi3_info())
}

/// `text` with the generated table replaced by the current one; `None` without markers.
pub fn with_current_table(text: &str) -> Option<String> {
    layer::with_current_table(crate::variables::info(), text)
}
