//! Involute geometry of the standard full-depth spur gear pair (h_a* = 1, c* = 0.25, no
//! profile shift), and the rigid-disc bodies.
//!
//! Mesh-phase convention used throughout: φ ∈ [0, 1) is the fraction of a base pitch
//! travelled since a new tooth pair entered contact at the start of active profile A.
//! A pair that enters at φ = 0 stays in contact for φ ∈ [0, ε); hence two pairs carry the
//! load for φ ∈ [0, ε − 1) and one pair for φ ∈ [ε − 1, 1) (for 1 < ε < 2).

use crate::params::{ParamError, Params};
use std::f64::consts::PI;

/// inv(x) = tan x − x (paper eq. 3).
pub(crate) fn involute(x: f64) -> f64 {
    libm::tan(x) - x
}

/// Derived geometry, all SI.
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    pub(crate) z_p: f64,
    pub(crate) z_g: f64,
    pub(crate) module: f64,
    pub(crate) face_width: f64,
    /// Nominal pressure angle α0 (rad).
    pub alpha0: f64,
    /// Pitch radii r = m z / 2.
    pub(crate) r_p: f64,
    pub(crate) r_g: f64,
    /// Base radii r_b = r cos α0 (torque arms of the mesh force).
    pub r_bp: f64,
    pub r_bg: f64,
    /// Tip radii r_a = r + m.
    pub(crate) r_ap: f64,
    pub(crate) r_ag: f64,
    /// Root radii r_f = r − 1.25 m.
    pub(crate) r_fp: f64,
    pub(crate) r_fg: f64,
    /// Bore radii.
    pub(crate) r_bore_p: f64,
    pub(crate) r_bore_g: f64,
    /// Nominal centre distance a0 = r_p + r_g.
    pub a0: f64,
    /// Base pitch p_b = π m cos α0.
    pub(crate) base_pitch: f64,
    /// Transverse contact ratio ε.
    pub(crate) contact_ratio: f64,
    /// Distance (m) along the line of action from the pinion's tangent point T1 to the start
    /// of active contact A (gear tip circle).
    pub(crate) loa_start: f64,
    /// Length of the path of contact A→E (m) = ε p_b.
    pub(crate) loa_length: f64,
    /// L0 = r_bp + r_bg = a0 cos α0, the backlash lever of paper eq. 2.
    pub(crate) l0: f64,
}

impl Geometry {
    pub fn new(p: &Params) -> Result<Geometry, ParamError> {
        let z_p = p.design.teeth_pinion as f64;
        let z_g = p.design.teeth_gear as f64;
        let m = p.design.module;
        let alpha0 = p.design.pressure_angle_nominal;
        let r_p = m * z_p / 2.0;
        let r_g = m * z_g / 2.0;
        let r_bp = r_p * libm::cos(alpha0);
        let r_bg = r_g * libm::cos(alpha0);
        let r_ap = r_p + m;
        let r_ag = r_g + m;
        let a0 = r_p + r_g;
        let base_pitch = PI * m * libm::cos(alpha0);
        let approach_p = (r_ap * r_ap - r_bp * r_bp).sqrt();
        let approach_g = (r_ag * r_ag - r_bg * r_bg).sqrt();
        let loa_length = approach_p + approach_g - a0 * libm::sin(alpha0);
        let contact_ratio = loa_length / base_pitch;
        if !(contact_ratio > 1.0 && contact_ratio < 2.0) {
            return Err(ParamError::Inconsistent(format!(
                "contact ratio {contact_ratio:.4} is outside (1, 2); the mesh model assumes \
                 alternating single and double tooth contact"
            )));
        }
        // Undercut check: the active profile must stay above the base circle.
        let loa_start = a0 * libm::sin(alpha0) - approach_g;
        if loa_start <= 0.0 {
            return Err(ParamError::Inconsistent(format!(
                "the pinion with {} teeth is undercut at α0 = {}° (contact starts below its base circle)",
                p.design.teeth_pinion,
                crate::params::Compact(p.design.pressure_angle_nominal.to_degrees())
            )));
        }
        Ok(Geometry {
            z_p,
            z_g,
            module: m,
            face_width: p.design.face_width,
            alpha0,
            r_p,
            r_g,
            r_bp,
            r_bg,
            r_ap,
            r_ag,
            r_fp: r_p - 1.25 * m,
            r_fg: r_g - 1.25 * m,
            r_bore_p: p.design.bore_diameter_pinion / 2.0,
            r_bore_g: p.design.bore_diameter_gear / 2.0,
            a0,
            base_pitch,
            contact_ratio,
            loa_start,
            loa_length,
            l0: r_bp + r_bg,
        })
    }

    /// Distance of the contact point from T1 along the line of action for a tooth pair that
    /// entered contact `phase_since_entry` base pitches ago (0 ≤ · ≤ ε).
    pub(crate) fn contact_position(&self, phase_since_entry: f64) -> f64 {
        self.loa_start + phase_since_entry * self.base_pitch
    }
}

/// Mass and polar inertia of a steel disc of face width `b` between `r_in` and `r_out`.
pub(crate) fn disc(density: f64, b: f64, r_in: f64, r_out: f64) -> (f64, f64) {
    let mass = density * b * PI * (r_out * r_out - r_in * r_in);
    let inertia = 0.5 * mass * (r_out * r_out + r_in * r_in);
    (mass, inertia)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contact_ratio_of_the_paper_gears() {
        let g = Geometry::new(&Params::default()).unwrap();
        assert!(
            (g.contact_ratio - 1.674).abs() < 0.005,
            "ε = {}",
            g.contact_ratio
        );
        assert!((g.a0 - 0.0850).abs() < 1e-12);
        assert!((g.l0 - g.a0 * g.alpha0.cos()).abs() < 1e-15);
        // r_f < r_b for these gears (r − 1.25 m < r cos α0 for z < 41.5 at α0 = 20°): the
        // potential-energy method needs the root segment below the base circle.
        assert!(g.r_fp < g.r_bp && g.r_fg < g.r_bg);
    }

    #[test]
    fn involute_function() {
        assert_eq!(involute(0.0), 0.0);
        let a = 20f64.to_radians();
        assert!((involute(a) - 0.014_904_383_9).abs() < 1e-9);
    }
}
