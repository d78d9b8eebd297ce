//! ISO 6336-1 (2006), method B: single stiffness c′ and mesh stiffness c_γα of a spur pair.
//!
//! Used as an independent cross-check of the potential-energy curve (a standard's empirical
//! fit to measurements and FE results, not a derivation from the same beam model).

use crate::geometry::Geometry;
use crate::params::{Compact, ParamError};

/// Young's modulus of steel the ISO coefficients refer to (Pa).
pub(crate) const ISO_STEEL_MODULUS: f64 = 206e9;

/// Result of ISO 6336-1 method B.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Iso6336Stiffness {
    /// Theoretical single stiffness c′_th (N/(mm·µm)) = 1/q′.
    pub c_th: f64,
    /// Single stiffness c′ (N/(mm·µm)) = c′_th C_M C_R C_B cos β · (E/E_st) · load factor:
    /// the maximum stiffness of one tooth pair per unit face width.
    pub c_prime: f64,
    /// Mesh stiffness c_γα (N/(mm·µm)) = c′ (0.75 ε_α + 0.25): mean over the mesh period.
    pub c_gamma_alpha: f64,
    /// Single-pair stiffness (N/m): c′ b.
    pub single_pair: f64,
    /// Mean mesh stiffness (N/m): c_γα b.
    pub mean: f64,
}

/// ISO 6336-1 method B for the pair in `geom` (spur, no profile shift, solid discs:
/// C_R = 1, basic rack dedendum h_fP = 1.25 m, C_M = 0.8).
///
/// `line_load` (N/mm) is F_t K_A / b; ISO reduces c′ by (line_load/100)^¼ below 100 N/mm.
/// `None` means "at least 100 N/mm" (no reduction), the value usually quoted.
pub fn iso6336_mesh_stiffness(
    geom: &Geometry,
    youngs_modulus: f64,
    line_load: Option<f64>,
) -> Result<Iso6336Stiffness, ParamError> {
    if !(youngs_modulus.is_finite() && youngs_modulus > 0.0) {
        return Err(ParamError::OutOfRange {
            field: "youngs_modulus",
            value: Compact(youngs_modulus).to_string(),
            allowed: "finite and > 0".into(),
        });
    }
    let load_factor = match line_load {
        None => 1.0,
        Some(w) if w.is_finite() && w > 0.0 => libm::pow((w / 100.0).min(1.0), 0.25),
        Some(w) => {
            return Err(ParamError::Inconsistent(format!(
                "ISO 6336 line load F_t K_A / b = {} N/mm must be finite and > 0",
                Compact(w)
            )));
        }
    };
    // q′ [mm·µm/N] with x₁ = x₂ = 0 (the profile-shift terms C4…C9 vanish).
    const C1: f64 = 0.04723;
    const C2: f64 = 0.15551;
    const C3: f64 = 0.25791;
    let q = C1 + C2 / geom.z_p + C3 / geom.z_g;
    let c_th = 1.0 / q;
    let c_m = 0.8;
    let c_r = 1.0;
    let h_fp_over_m = 1.25;
    let alpha_deg = geom.alpha0.to_degrees();
    let c_b = (1.0 + 0.5 * (1.2 - h_fp_over_m)) * (1.0 - 0.02 * (20.0 - alpha_deg));
    let cos_beta = 1.0; // spur
    let c_prime =
        c_th * c_m * c_r * c_b * cos_beta * (youngs_modulus / ISO_STEEL_MODULUS) * load_factor;
    let c_gamma_alpha = c_prime * (0.75 * geom.contact_ratio + 0.25);
    // N/(mm·µm) × b[mm] = N/µm = 1e6 N/m.
    let b_mm = geom.face_width * 1e3;
    let single_pair = c_prime * b_mm * 1e6;
    let mean = c_gamma_alpha * b_mm * 1e6;
    if !(mean.is_finite() && mean > 0.0 && single_pair.is_finite() && single_pair > 0.0) {
        return Err(ParamError::Inconsistent(format!(
            "ISO 6336 mesh stiffness is not finite and positive (c′ = {}, c_γα = {})",
            Compact(c_prime),
            Compact(c_gamma_alpha)
        )));
    }
    Ok(Iso6336Stiffness {
        c_th,
        c_prime,
        c_gamma_alpha,
        single_pair,
        mean,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Params;

    fn geom() -> Geometry {
        Geometry::new(&Params::default()).unwrap()
    }

    #[test]
    fn method_b_for_the_default_pair() {
        let iso = iso6336_mesh_stiffness(&geom(), 207e9, None).unwrap();
        // ISO 6336-1 method B for this pair gives c′ ≈ 13.2 and c_γα ≈ 19.8 N/(mm·µm),
        // ≈ 2.0e8 N/m for b = 10 mm.
        assert!(
            (iso.c_prime - 13.2).abs() / 13.2 < 0.01,
            "c′ = {}",
            iso.c_prime
        );
        assert!(
            (iso.c_gamma_alpha - 19.8).abs() / 19.8 < 0.01,
            "c_γα = {}",
            iso.c_gamma_alpha
        );
        assert!(
            (iso.mean - 2.0e8).abs() / 2.0e8 < 0.02,
            "mean = {}",
            iso.mean
        );
        assert!((iso.single_pair / iso.mean - 1.0 / (0.75 * 1.674 + 0.25)).abs() < 0.01);
    }

    #[test]
    fn scales_with_modulus_face_width_and_light_load() {
        let g = geom();
        let a = iso6336_mesh_stiffness(&g, 206e9, None).unwrap();
        let b = iso6336_mesh_stiffness(&g, 412e9, None).unwrap();
        assert!((b.mean / a.mean - 2.0).abs() < 1e-12);
        let mut p = Params::default();
        p.design.face_width *= 3.0;
        let wide = iso6336_mesh_stiffness(&Geometry::new(&p).unwrap(), 206e9, None).unwrap();
        assert!((wide.mean / a.mean - 3.0).abs() < 1e-12);
        assert_eq!(wide.c_prime, a.c_prime);
        // Below 100 N/mm the standard softens c′ by (w/100)^¼; above it nothing changes.
        let light = iso6336_mesh_stiffness(&g, 206e9, Some(6.25)).unwrap();
        assert!((light.c_prime / a.c_prime - 0.5).abs() < 1e-12);
        let heavy = iso6336_mesh_stiffness(&g, 206e9, Some(500.0)).unwrap();
        assert_eq!(heavy.c_prime, a.c_prime);
        assert!(iso6336_mesh_stiffness(&g, 206e9, Some(f64::NAN)).is_err());
        assert!(iso6336_mesh_stiffness(&g, -1.0, None).is_err());
    }
}
