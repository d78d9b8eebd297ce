//! Potential-energy (Yang & Lin / Tian / Chaari) stiffness of ONE meshing tooth pair as a
//! function of the contact position along the line of action, with the Sainsot et al. (2004)
//! fillet-foundation term. `docs/stiffness.md` states every formula used here.
//!
//! Each tooth is a non-uniform cantilever on the tooth centre line, loaded at the contact
//! point by the normal force F along the line of action. The strain energies of bending,
//! shear and axial compression give compliances 1/k_b, 1/k_s, 1/k_a; the body deflection
//! under the root gives 1/k_f; Hertzian flattening 1/k_h is shared by the pair. All act in
//! series: 1/k_pair = 1/k_h + Σ_{pinion, gear} (1/k_b + 1/k_s + 1/k_a + 1/k_f).
//!
//! Coordinates of one tooth (origin at the gear centre): x along the tooth centre line,
//! h the half thickness. The involute flank is parametrised by α ∈ [−α₂, α₁]:
//!   h(α) = r_b[(α + α₂) cos α − sin α],  x(α) = r_b[(α + α₂) sin α + cos α],
//!   dx/dα = r_b (α + α₂) cos α,
//! where α₂ = π/(2z) + inv α₀ is the half tooth angle on the base circle and α₁ the angle of
//! the line of action with the normal to the centre line at the contact point,
//! α₁ = tan α_c − α₂ (α_c: pressure angle at the contact radius).

use super::quadrature::GaussLegendre;
use crate::geometry::{Geometry, involute};
use crate::params::{Compact, ParamError, Params};
use std::f64::consts::PI;

/// Linear-elastic isotropic material of both gears.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Material {
    /// Young's modulus E (Pa).
    pub(crate) youngs_modulus: f64,
    /// Poisson ratio ν (dimensionless).
    pub(crate) poisson_ratio: f64,
}

impl Material {
    pub(crate) fn from_params(p: &Params) -> Material {
        Material {
            youngs_modulus: p.design.youngs_modulus,
            poisson_ratio: p.design.poisson_ratio,
        }
    }

    /// Shear modulus G (Pa) = E / (2 (1 + ν)).
    pub(crate) fn shear_modulus(&self) -> f64 {
        self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))
    }

    fn validate(&self) -> Result<(), ParamError> {
        let e = self.youngs_modulus;
        if !(e.is_finite() && e > 0.0) {
            return Err(ParamError::OutOfRange {
                field: "youngs_modulus",
                value: Compact(e).to_string(),
                allowed: "finite and > 0".into(),
            });
        }
        let nu = self.poisson_ratio;
        if !(nu.is_finite() && nu > -1.0 && nu < 0.5) {
            return Err(ParamError::OutOfRange {
                field: "poisson_ratio",
                value: Compact(nu).to_string(),
                allowed: "in (-1, 0.5)".into(),
            });
        }
        Ok(())
    }
}

/// True for a finite value > 0 (false for NaN, which the checks below must reject).
pub(crate) fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

/// Compliances of one tooth for a unit normal force at the contact point (m/N).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ToothCompliance {
    pub(crate) bending: f64,
    pub(crate) shear: f64,
    pub(crate) axial: f64,
    /// Fillet-foundation (gear body) deflection, Sainsot et al. (2004).
    pub(crate) foundation: f64,
}

impl ToothCompliance {
    pub(crate) fn total(&self) -> f64 {
        self.bending + self.shear + self.axial + self.foundation
    }
}

/// Compliances of one tooth pair (m/N).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PairCompliance {
    /// Hertzian contact 1/k_h = 4(1 − ν²)/(π E b) (Yang & Lin), independent of position.
    pub(crate) hertz: f64,
    pub(crate) pinion: ToothCompliance,
    pub(crate) gear: ToothCompliance,
}

impl PairCompliance {
    pub(crate) fn total(&self) -> f64 {
        self.hertz + self.pinion.total() + self.gear.total()
    }
    /// Pair stiffness k_pair (N/m) = 1 / total compliance.
    pub(crate) fn stiffness(&self) -> f64 {
        1.0 / self.total()
    }
}

/// The regression coefficients X* = L*, M*, P*, Q* of Sainsot, Velex & Duverger (2004),
/// Table 1: X* = A/θ_f² + B h_fi² + C h_fi/θ_f + D/θ_f + E h_fi + F.
const SAINSOT: [[f64; 6]; 4] = [
    // A            B            C             D            E        F
    [-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045], // L*
    [60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086], // M*
    [-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236],  // P*
    [
        -6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904,
    ], // Q*
];

/// Sainsot's fillet-foundation coefficients evaluated for one gear.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FoundationCoefficients {
    /// h_fi = r_f / r_int (root radius over bore radius).
    pub(crate) h_fi: f64,
    /// θ_f: half angle of the tooth thickness at the root circle (rad).
    pub(crate) theta_f: f64,
    pub(crate) l: f64,
    pub(crate) m: f64,
    pub(crate) p: f64,
    pub(crate) q: f64,
}

impl FoundationCoefficients {
    fn new(h_fi: f64, theta_f: f64) -> Self {
        let x = |c: &[f64; 6]| {
            c[0] / (theta_f * theta_f)
                + c[1] * h_fi * h_fi
                + c[2] * h_fi / theta_f
                + c[3] / theta_f
                + c[4] * h_fi
                + c[5]
        };
        FoundationCoefficients {
            h_fi,
            theta_f,
            l: x(&SAINSOT[0]),
            m: x(&SAINSOT[1]),
            p: x(&SAINSOT[2]),
            q: x(&SAINSOT[3]),
        }
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct BeamIntegrals {
    moment_involute: f64,
    moment_root: f64,
    area_involute: f64,
    area_root: f64,
}

/// Geometry of one tooth as the potential-energy method sees it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ToothProfile {
    pub(crate) base_radius: f64,
    pub(crate) root_radius: f64,
    pub(crate) tip_radius: f64,
    pub(crate) bore_radius: f64,
    /// α₂ (rad) = π/(2z) + inv α₀.
    pub(crate) half_base_angle: f64,
    /// Lower limit of the involute integral in α: −α₂ when r_f < r_b (the involute starts at
    /// the base circle), otherwise the α where the involute meets the root circle.
    pub(crate) involute_start: f64,
    /// Half thickness of the root section (m), at the root circle.
    pub(crate) root_half_thickness: f64,
    /// x of the root section (m), where the beam is clamped and the body term attaches.
    pub(crate) root_section: f64,
    /// x of the base-circle end of the straight root segment (= root_section when r_f ≥ r_b).
    pub(crate) base_section: f64,
    /// S_f: chordal tooth thickness at the root circle (m).
    pub(crate) root_thickness: f64,
    pub(crate) foundation: FoundationCoefficients,
}

impl ToothProfile {
    /// `which` names the gear ("pinion"/"gear") in error messages.
    fn new(
        z: f64,
        alpha0: f64,
        r_b: f64,
        r_f: f64,
        r_a: f64,
        r_bore: f64,
        which: &'static str,
    ) -> Result<ToothProfile, ParamError> {
        let alpha2 = PI / (2.0 * z) + involute(alpha0);
        let (involute_start, root_half_thickness, root_section, base_section) = if r_f < r_b {
            // Root segment between root and base circle: a straight-sided block of the
            // base-circle half thickness h_b = r_b sin α₂ (Wan et al. 2014, Ma et al. 2015),
            // clamped where its sides meet the root circle.
            let h_b = r_b * libm::sin(alpha2);
            let x_f = (r_f * r_f - h_b * h_b).sqrt();
            (-alpha2, h_b, x_f, r_b * libm::cos(alpha2))
        } else {
            // The involute reaches down to the root circle: start where its radius is r_f,
            // i.e. α + α₂ = tan α_rf with cos α_rf = r_b / r_f.
            let alpha_rf = libm::acos(r_b / r_f);
            let start = libm::tan(alpha_rf) - alpha2;
            let h = r_b * ((start + alpha2) * libm::cos(start) - libm::sin(start));
            let x = r_b * ((start + alpha2) * libm::sin(start) + libm::cos(start));
            (start, h, x, x)
        };
        if !positive(root_half_thickness) {
            return Err(ParamError::Inconsistent(format!(
                "the {which} tooth has no thickness at its root circle"
            )));
        }
        if !positive(r_bore) {
            return Err(ParamError::Inconsistent(format!(
                "bore_diameter_{which} = 0: the potential-energy stiffness needs the bore radius \
                 (Sainsot fillet-foundation term); give a bore > 0 or explicit mesh stiffness values"
            )));
        }
        let theta_f = libm::asin(root_half_thickness / r_f);
        let foundation = FoundationCoefficients::new(r_f / r_bore, theta_f);
        Ok(ToothProfile {
            base_radius: r_b,
            root_radius: r_f,
            tip_radius: r_a,
            bore_radius: r_bore,
            half_base_angle: alpha2,
            involute_start,
            root_half_thickness,
            root_section,
            base_section,
            root_thickness: 2.0 * root_half_thickness,
            foundation,
        })
    }

    /// The load angle α₁ for a contact point at distance `d` from this gear's tangent point
    /// on the line of action: tan α_c = d / r_b, α₁ = tan α_c − α₂.
    pub(crate) fn load_angle(&self, d: f64) -> f64 {
        d / self.base_radius - self.half_base_angle
    }

    /// Half thickness h(α) of the involute section.
    pub(crate) fn half_thickness(&self, alpha: f64) -> f64 {
        let a2 = self.half_base_angle;
        self.base_radius * ((alpha + a2) * libm::cos(alpha) - libm::sin(alpha))
    }

    /// Distance x(α) of the involute section from the gear centre.
    #[cfg(test)]
    pub(crate) fn section(&self, alpha: f64) -> f64 {
        let a2 = self.half_base_angle;
        self.base_radius * ((alpha + a2) * libm::sin(alpha) + libm::cos(alpha))
    }

    /// The geometric integrals of the beam terms for load angle α₁, split into the involute
    /// part and the straight root segment: ∫ (r_b − x cos α₁)² / h³ dx and ∫ dx / h.
    fn beam_integrals(&self, alpha1: f64, quad: &GaussLegendre) -> BeamIntegrals {
        let r_b = self.base_radius;
        let a2 = self.half_base_angle;
        let cos1 = libm::cos(alpha1);
        // Bending moment per unit force at a section x: the perpendicular distance from the
        // section centre (x, 0) to the line of action, r_b − x cos α₁ (this already contains
        // the F sin α₁ · h_c counter-moment of the radial component).
        let arm = |x: f64| r_b - x * cos1;
        let mut out = BeamIntegrals::default();
        // Involute part, integrated in α with dx = r_b (α + α₂) cos α dα.
        if alpha1 > self.involute_start {
            let half = 0.5 * (alpha1 - self.involute_start);
            let mid = 0.5 * (alpha1 + self.involute_start);
            // One pass over the nodes for both integrals (same abscissae).
            for (t, w) in quad.pairs() {
                let alpha = mid + half * t;
                let (s, c) = libm::sincos(alpha);
                let u = alpha + a2;
                let h = r_b * (u * c - s);
                let x = r_b * (u * s + c);
                let dx = w * half * r_b * u * c;
                let m = arm(x);
                out.moment_involute += m * m / (h * h * h) * dx;
                out.area_involute += dx / h;
            }
        }
        // Straight root segment [x_f, x_b] of constant half thickness h_b (exact integrals:
        // the arm is linear in x, ∫ arm² dx = L (a_f² + a_f a_b + a_b²) / 3).
        let len = self.base_section - self.root_section;
        if len > 0.0 {
            let h = self.root_half_thickness;
            let af = arm(self.root_section);
            let ab = arm(self.base_section);
            out.moment_root = len * (af * af + af * ab + ab * ab) / 3.0 / (h * h * h);
            out.area_root = len / h;
        }
        out
    }

    /// Compliances of this tooth under a unit normal force with load angle α₁.
    pub(crate) fn compliance(
        &self,
        alpha1: f64,
        material: &Material,
        face_width: f64,
        quad: &GaussLegendre,
    ) -> ToothCompliance {
        let e = material.youngs_modulus;
        let g = material.shear_modulus();
        let b = face_width;
        let r_b = self.base_radius;
        let (sin1, cos1) = libm::sincos(alpha1);
        let ints = self.beam_integrals(alpha1, quad);
        let bending = ints.moment_involute + ints.moment_root;
        let inv_area = ints.area_involute + ints.area_root;
        // I = (2h)³ b / 12 = 2 h³ b / 3 and A = 2 h b.
        let bending = bending * 3.0 / (2.0 * e * b);
        let shear = 1.2 * cos1 * cos1 * inv_area / (2.0 * g * b);
        let axial = sin1 * sin1 * inv_area / (2.0 * e * b);

        // Sainsot et al. (2004): u_f is the distance along the centre line from the root
        // section to the point where the line of action crosses it, x = r_b / cos α₁.
        let fc = &self.foundation;
        let u = (r_b / cos1 - self.root_section) / self.root_thickness;
        let tan1 = sin1 / cos1;
        let foundation =
            cos1 * cos1 / (e * b) * (fc.l * u * u + fc.m * u + fc.p * (1.0 + fc.q * tan1 * tan1));

        ToothCompliance {
            bending,
            shear,
            axial,
            foundation,
        }
    }
}

/// The stiffness of one tooth pair along the path of contact.
#[derive(Debug, Clone)]
pub struct ToothPair {
    pub(crate) pinion: ToothProfile,
    pub(crate) gear: ToothProfile,
    pub(crate) material: Material,
    pub(crate) face_width: f64,
    /// Distance T1T2 between the tangent points of the line of action (m).
    pub(crate) tangent_distance: f64,
    /// Contact positions (from T1) of the start A and end E of the path of contact (m).
    pub(crate) start: f64,
    pub(crate) end: f64,
    quad: GaussLegendre,
}

impl ToothPair {
    /// Default Gauss–Legendre order: converged to < 1e-12 relative (see tests).
    pub(crate) const DEFAULT_QUADRATURE_POINTS: usize = 24;

    pub(crate) fn new(geom: &Geometry, material: Material) -> Result<ToothPair, ParamError> {
        Self::with_quadrature(geom, material, Self::DEFAULT_QUADRATURE_POINTS)
    }

    pub(crate) fn with_quadrature(
        geom: &Geometry,
        material: Material,
        points: usize,
    ) -> Result<ToothPair, ParamError> {
        material.validate()?;
        if !(geom.face_width.is_finite() && geom.face_width > 0.0) {
            return Err(ParamError::OutOfRange {
                field: "face_width",
                value: Compact(geom.face_width).to_string(),
                allowed: "finite and > 0".into(),
            });
        }
        let pinion = ToothProfile::new(
            geom.z_p,
            geom.alpha0,
            geom.r_bp,
            geom.r_fp,
            geom.r_ap,
            geom.r_bore_p,
            "pinion",
        )?;
        let gear = ToothProfile::new(
            geom.z_g,
            geom.alpha0,
            geom.r_bg,
            geom.r_fg,
            geom.r_ag,
            geom.r_bore_g,
            "gear",
        )?;
        let pair = ToothPair {
            pinion,
            gear,
            material,
            face_width: geom.face_width,
            tangent_distance: geom.a0 * libm::sin(geom.alpha0),
            start: geom.contact_position(0.0),
            end: geom.contact_position(geom.contact_ratio),
            quad: GaussLegendre::new(points),
        };
        // The whole path of contact must lie on the involute flanks of both teeth, above the
        // lower limit of the beam integral, and the teeth must not be pointed at the tip.
        for (tooth, d_low, d_tip, which) in [
            (&pair.pinion, pair.start, pair.end, "pinion"),
            (
                &pair.gear,
                pair.tangent_distance - pair.end,
                pair.tangent_distance - pair.start,
                "gear",
            ),
        ] {
            if !positive(tooth.load_angle(d_low) - tooth.involute_start) {
                return Err(ParamError::Inconsistent(format!(
                    "the {which} is undercut: contact starts below the start of its involute flank"
                )));
            }
            if !positive(tooth.half_thickness(tooth.load_angle(d_tip))) {
                return Err(ParamError::Inconsistent(format!(
                    "the {which} teeth are pointed: zero thickness at the tip contact"
                )));
            }
        }
        Ok(pair)
    }

    /// Number of Gauss–Legendre points of the profile integrals.
    #[cfg(test)]
    pub(crate) fn quadrature_points(&self) -> usize {
        self.quad.len()
    }

    /// Load angles (α₁ pinion, α₁ gear) for a contact at distance `s` from T1.
    pub(crate) fn load_angles(&self, s: f64) -> (f64, f64) {
        (
            self.pinion.load_angle(s),
            self.gear.load_angle(self.tangent_distance - s),
        )
    }

    /// All compliance terms of the pair for a contact at distance `s` from T1 (m/N).
    /// `s` should lie in the path of contact [start, end]; slightly outside it the
    /// formulas continue analytically (used for derivatives at the zone ends).
    pub(crate) fn compliance(&self, s: f64) -> PairCompliance {
        let e = self.material.youngs_modulus;
        let nu = self.material.poisson_ratio;
        let b = self.face_width;
        let (a1p, a1g) = self.load_angles(s);
        PairCompliance {
            hertz: 4.0 * (1.0 - nu * nu) / (PI * e * b),
            pinion: self.pinion.compliance(a1p, &self.material, b, &self.quad),
            gear: self.gear.compliance(a1g, &self.material, b, &self.quad),
        }
    }

    /// Pair stiffness k_pair(s) (N/m).
    pub fn stiffness(&self, s: f64) -> f64 {
        self.compliance(s).stiffness()
    }
}

/// Stiffness (N/m) of ONE tooth pair in contact at distance `s` (m) from T1 along the line of
/// action. `s` must lie on the path of contact [A, E] = `geom.contact_position(0..=ε)`.
#[cfg(test)]
pub(crate) fn pair_stiffness(
    geom: &Geometry,
    material: Material,
    s: f64,
) -> Result<f64, ParamError> {
    let pair = ToothPair::new(geom, material)?;
    let tol = 1e-9 * geom.base_pitch;
    if !(s >= pair.start - tol && s <= pair.end + tol) {
        return Err(ParamError::Inconsistent(format!(
            "contact position {} m is outside the path of contact [{}, {}] m",
            Compact(s),
            Compact(pair.start),
            Compact(pair.end)
        )));
    }
    let k = pair.stiffness(s);
    if k.is_finite() && k > 0.0 {
        Ok(k)
    } else {
        Err(ParamError::Inconsistent(format!(
            "the potential-energy pair stiffness at s = {} m is {} (not finite and positive)",
            Compact(s),
            Compact(k)
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup(p: &Params) -> (Geometry, ToothPair) {
        let g = Geometry::new(p).unwrap();
        let pair = ToothPair::new(&g, Material::from_params(p)).unwrap();
        (g, pair)
    }

    /// Contact positions from A to E.
    fn path(g: &Geometry, n: usize) -> Vec<f64> {
        (0..=n)
            .map(|j| g.contact_position(g.contact_ratio * j as f64 / n as f64))
            .collect()
    }

    #[test]
    fn involute_section_lies_on_the_involute() {
        // Independent check of h(α), x(α): the point must sit at radius r_b/cos α_r with
        // polar angle α₂ − inv α_r from the centre line, where tan α_r = α + α₂.
        let (_, pair) = setup(&Params::default());
        for tooth in [&pair.pinion, &pair.gear] {
            for j in 0..=20 {
                let alpha = -tooth.half_base_angle + 0.02 * j as f64;
                let (h, x) = (tooth.half_thickness(alpha), tooth.section(alpha));
                let alpha_r = (alpha + tooth.half_base_angle).atan();
                let r = tooth.base_radius / alpha_r.cos();
                assert!(((h * h + x * x).sqrt() - r).abs() < 1e-12 * r);
                let polar = (h / x).atan();
                assert!((polar - (tooth.half_base_angle - involute(alpha_r))).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn quadrature_is_converged() {
        // Doubling the Gauss–Legendre points must not change k_pair (brief: < 1e-6).
        let p = Params::default();
        let g = Geometry::new(&p).unwrap();
        let m = Material::from_params(&p);
        let n = ToothPair::DEFAULT_QUADRATURE_POINTS;
        let a = ToothPair::with_quadrature(&g, m, n).unwrap();
        let b = ToothPair::with_quadrature(&g, m, 2 * n).unwrap();
        assert_eq!(a.quadrature_points(), n);
        let worst = path(&g, 100)
            .into_iter()
            .map(|s| (a.stiffness(s) / b.stiffness(s) - 1.0).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-10, "24 vs 48 points: {worst:e}");
        // …and a rule that is too coarse is detected by the same measure.
        let coarse = ToothPair::with_quadrature(&g, m, 3).unwrap();
        let s = g.contact_position(g.contact_ratio);
        assert!((coarse.stiffness(s) / b.stiffness(s) - 1.0).abs() > 1e-6);
    }

    #[test]
    fn involute_integrals_match_an_independent_parametrisation() {
        // Re-derive ∫ arm²/h³ dx and ∫ dx/h over the involute flank with the profile written
        // in the radius r (polar angle α₂ − inv α_r, geometry.rs's `involute`), composite
        // Simpson in r, and dx/dr by central differences: nothing shared with the α-form.
        let (g, pair) = setup(&Params::default());
        for (tooth, d) in [
            (&pair.pinion, g.contact_position(0.9)),
            (&pair.gear, pair.tangent_distance - g.contact_position(0.2)),
        ] {
            let alpha1 = tooth.load_angle(d);
            let ints = tooth.beam_integrals(alpha1, &GaussLegendre::new(24));
            let (r_b, a2, c1) = (tooth.base_radius, tooth.half_base_angle, alpha1.cos());
            let profile = |r: f64| {
                let alpha_r = (r_b / r).min(1.0).acos();
                let psi = a2 - involute(alpha_r);
                (r * psi.cos(), r * psi.sin()) // (x, h)
            };
            let r_c = (r_b * r_b + d * d).sqrt();
            let n = 4000;
            let dr = (r_c - r_b) / n as f64;
            let (mut moment, mut area) = (0.0, 0.0);
            for j in 0..=n {
                let r = r_b + j as f64 * dr;
                let w = if j == 0 || j == n {
                    1.0
                } else if j % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                let eps = 1e-7 * dr;
                let (lo, hi) = (
                    if j == 0 { r } else { r - eps },
                    if j == n { r } else { r + eps },
                );
                let dxdr = (profile(hi).0 - profile(lo).0) / (hi - lo);
                let (x, h) = profile(r);
                moment += w * (r_b - x * c1).powi(2) / h.powi(3) * dxdr;
                area += w * dxdr / h;
            }
            moment *= dr / 3.0;
            area *= dr / 3.0;
            assert!(
                (ints.moment_involute / moment - 1.0).abs() < 1e-5,
                "{} vs {moment}",
                ints.moment_involute
            );
            assert!(
                (ints.area_involute / area - 1.0).abs() < 1e-5,
                "{} vs {area}",
                ints.area_involute
            );
        }
    }

    #[test]
    fn a_uniform_block_is_a_textbook_cantilever() {
        // Only the straight segment, loaded perpendicular to the centre line (α₁ = 0) at its
        // free end x = r_b: Euler–Bernoulli F L³/(3EI) and Timoshenko 1.2 F L/(G A).
        let (_, pair) = setup(&Params::default());
        let (h, x_f, r_b) = (2e-3, 28e-3, 33e-3);
        let block = ToothProfile {
            base_radius: r_b,
            involute_start: 1.0, // above α₁ = 0: no involute part
            root_half_thickness: h,
            root_section: x_f,
            base_section: r_b,
            ..pair.pinion.clone()
        };
        let m = Material::from_params(&Params::default());
        let b = 10e-3;
        let c = block.compliance(0.0, &m, b, &GaussLegendre::new(4));
        let (len, inertia, area) = (r_b - x_f, 2.0 * h.powi(3) * b / 3.0, 2.0 * h * b);
        let euler = len.powi(3) / (3.0 * m.youngs_modulus * inertia);
        let timoshenko = 1.2 * len / (m.shear_modulus() * area);
        assert!(
            (c.bending / euler - 1.0).abs() < 1e-12,
            "{} vs {euler}",
            c.bending
        );
        assert!((c.shear / timoshenko - 1.0).abs() < 1e-12);
        assert_eq!(c.axial, 0.0);
    }

    #[test]
    fn shear_and_axial_terms_share_the_section_integral() {
        // Both are ∫ dx/(2hb) weighted by 1.2 cos²α₁/G and sin²α₁/E respectively, so their
        // ratio is exactly 2.4 (1 + ν) / tan²α₁ (Timoshenko shear factor 1.2).
        let p = Params::default();
        let (g, pair) = setup(&p);
        for s in path(&g, 6) {
            let c = pair.compliance(s);
            let (a1p, a1g) = pair.load_angles(s);
            for (t, a1) in [(c.pinion, a1p), (c.gear, a1g)] {
                let want = 2.4 * (1.0 + p.design.poisson_ratio) / a1.tan().powi(2);
                assert!((t.shear / t.axial / want - 1.0).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn root_segment_closed_form_matches_quadrature() {
        let (g, pair) = setup(&Params::default());
        let q = GaussLegendre::new(8);
        for s in path(&g, 5) {
            let (a1p, _) = pair.load_angles(s);
            let t = &pair.pinion;
            let ints = t.beam_integrals(a1p, &q);
            let h = t.root_half_thickness;
            let c = a1p.cos();
            let moment = q.integrate(t.root_section, t.base_section, |x| {
                (t.base_radius - x * c).powi(2) / h.powi(3)
            });
            let area = q.integrate(t.root_section, t.base_section, |_| 1.0 / h);
            assert!(ints.moment_root > 0.0 && ints.area_root > 0.0);
            assert!((ints.moment_root / moment - 1.0).abs() < 1e-13);
            assert!((ints.area_root / area - 1.0).abs() < 1e-13);
        }
    }

    #[test]
    fn root_segment_exists_below_the_base_circle() {
        // r_f < r_b for both default gears: the block must span exactly root → base section.
        let (_, pair) = setup(&Params::default());
        for t in [&pair.pinion, &pair.gear] {
            assert!(t.root_radius < t.base_radius);
            assert_eq!(t.involute_start, -t.half_base_angle);
            let h_b = t.base_radius * t.half_base_angle.sin();
            assert!((t.root_half_thickness - h_b).abs() < 1e-15);
            assert!((t.base_section - t.section(-t.half_base_angle)).abs() < 1e-15);
            let r_corner = (t.root_section.powi(2) + h_b * h_b).sqrt();
            assert!((r_corner - t.root_radius).abs() < 1e-15);
        }
        // Many teeth: the root circle is above the base circle and the involute starts there.
        let mut p = Params::default();
        p.design.teeth_pinion = 60;
        p.design.teeth_gear = 80;
        p.design.bore_diameter_pinion = 30e-3;
        p.design.bore_diameter_gear = 40e-3;
        let (_, pair) = setup(&p);
        for t in [&pair.pinion, &pair.gear] {
            assert!(t.root_radius > t.base_radius);
            let (h, x) = (
                t.half_thickness(t.involute_start),
                t.section(t.involute_start),
            );
            assert!(((h * h + x * x).sqrt() - t.root_radius).abs() < 1e-12);
            assert_eq!(t.root_section, t.base_section);
        }
    }

    #[test]
    fn every_term_scales_as_elasticity_says() {
        let p = Params::default();
        let (g, pair) = setup(&p);
        let s = g.contact_position(0.8);
        let c0 = pair.compliance(s);
        // Twice E: every compliance halves, k doubles exactly.
        let stiff = ToothPair::new(
            &g,
            Material {
                youngs_modulus: 2.0 * p.design.youngs_modulus,
                ..Material::from_params(&p)
            },
        )
        .unwrap();
        let c1 = stiff.compliance(s);
        assert!((c1.stiffness() / c0.stiffness() - 2.0).abs() < 1e-12);
        for (a, b) in [
            (c0.pinion.bending, c1.pinion.bending),
            (c0.pinion.shear, c1.pinion.shear),
            (c0.gear.axial, c1.gear.axial),
            (c0.gear.foundation, c1.gear.foundation),
            (c0.hertz, c1.hertz),
        ] {
            assert!((a / b - 2.0).abs() < 1e-12);
        }
        // Poisson ratio enters only through G (shear ∝ 1 + ν) and Hertz (∝ 1 − ν²).
        let nu2 = ToothPair::new(
            &g,
            Material {
                poisson_ratio: 0.1,
                ..Material::from_params(&p)
            },
        )
        .unwrap()
        .compliance(s);
        assert_eq!(nu2.pinion.bending, c0.pinion.bending);
        assert_eq!(nu2.pinion.foundation, c0.pinion.foundation);
        assert!((nu2.pinion.shear / c0.pinion.shear - 1.1 / 1.3).abs() < 1e-12);
        assert!((nu2.hertz / c0.hertz - 0.99 / 0.91).abs() < 1e-12);
        // Face width: all terms are per unit width, so k is proportional to b.
        let mut wide = p.clone();
        wide.design.face_width = 3.0 * p.design.face_width;
        let (gw, pw) = setup(&wide);
        let kw = pw.stiffness(gw.contact_position(0.8));
        assert!((kw / c0.stiffness() - 3.0).abs() < 1e-12);
    }

    #[test]
    fn terms_follow_the_contact_point() {
        let (g, pair) = setup(&Params::default());
        let cs: Vec<PairCompliance> = path(&g, 40)
            .into_iter()
            .map(|s| pair.compliance(s))
            .collect();
        for w in cs.windows(2) {
            // Contact climbs the pinion tooth and descends the gear tooth from A to E:
            // longer lever and steeper load on the pinion, the reverse on the gear.
            assert!(w[1].pinion.bending > w[0].pinion.bending);
            assert!(w[1].gear.bending < w[0].gear.bending);
            assert!(w[1].pinion.axial > w[0].pinion.axial);
            assert!(w[1].gear.axial < w[0].gear.axial);
            assert!(w[1].pinion.foundation > w[0].pinion.foundation);
            assert!(w[1].gear.foundation < w[0].gear.foundation);
            assert_eq!(w[1].hertz, w[0].hertz);
        }
        let c = cs[0];
        let m = Material::from_params(&Params::default());
        let expected = 4.0 * (1.0 - 0.09) / (PI * m.youngs_modulus * g.face_width);
        assert!((c.hertz / expected - 1.0).abs() < 1e-14);
    }

    /// Torsional compliance along the line of action of an annular disc clamped at r_i and
    /// twisted by a torque F r_b applied at r_o: θ = T/(4πGb) (1/r_i² − 1/r_o²).
    fn disc_torsion(r_b: f64, r_i: f64, r_o: f64, g: f64, b: f64) -> f64 {
        r_b * r_b / (4.0 * PI * g * b) * (1.0 / (r_i * r_i) - 1.0 / (r_o * r_o))
    }

    #[test]
    fn body_term_grows_with_the_body_like_disc_torsion() {
        // Sainsot's FE bodies are clamped at the bore: a smaller bore means more body between
        // the clamp and the tooth, hence more compliance. The change must match the exact
        // elastic torsion of the annulus (the bulk of that body deflection) within 10 %.
        let mut small = Params::default();
        small.design.bore_diameter_pinion = 10e-3;
        small.design.bore_diameter_gear = 15e-3;
        let mut large = Params::default();
        large.design.bore_diameter_pinion = 20e-3;
        large.design.bore_diameter_gear = 30e-3;
        let (g, ps) = setup(&small);
        let (_, pl) = setup(&large);
        let gm = Material::from_params(&small).shear_modulus();
        let b = g.face_width;
        let tors = |p: &Params| {
            disc_torsion(g.r_bp, p.design.bore_diameter_pinion / 2.0, g.r_fp, gm, b)
                + disc_torsion(g.r_bg, p.design.bore_diameter_gear / 2.0, g.r_fg, gm, b)
        };
        let d_torsion = tors(&small) - tors(&large);
        for s in path(&g, 8) {
            let (a, c) = (ps.compliance(s), pl.compliance(s));
            assert_eq!(a.pinion.bending, c.pinion.bending);
            let d_found =
                a.pinion.foundation + a.gear.foundation - c.pinion.foundation - c.gear.foundation;
            assert!(d_found > 0.0);
            assert!(
                (d_found / d_torsion - 1.0).abs() < 0.10,
                "Δ foundation {d_found:e} vs Δ disc torsion {d_torsion:e}"
            );
        }
    }

    #[test]
    fn identical_gears_give_a_symmetric_pair_curve() {
        let mut p = Params::default();
        p.design.teeth_gear = 27;
        p.design.bore_diameter_gear = Params::default().design.bore_diameter_pinion;
        let (g, pair) = setup(&p);
        let (sa, se) = (pair.start, pair.end);
        for j in 0..=10 {
            let s = sa + (se - sa) * j as f64 / 10.0;
            let mirror = sa + se - s;
            let (k, km) = (pair.stiffness(s), pair.stiffness(mirror));
            assert!((k / km - 1.0).abs() < 1e-12, "{s}: {k} vs {km}");
        }
        // …and the default (unequal) pair is not symmetric.
        let (g0, p0) = setup(&Params::default());
        let (a, e) = (
            g0.contact_position(0.0),
            g0.contact_position(g0.contact_ratio),
        );
        assert!((p0.stiffness(a) / p0.stiffness(e) - 1.0).abs() > 1e-3);
        let _ = g;
    }

    #[test]
    fn bad_geometry_and_positions_are_errors() {
        let mut p = Params::default();
        p.design.bore_diameter_gear = 0.0;
        let g = Geometry::new(&p).unwrap();
        let err = ToothPair::new(&g, Material::from_params(&p)).unwrap_err();
        assert!(err.to_string().contains("bore_diameter_gear"), "{err}");

        let p = Params::default();
        let g = Geometry::new(&p).unwrap();
        let m = Material::from_params(&p);
        let inside = g.contact_position(0.5);
        let k = pair_stiffness(&g, m, inside).unwrap();
        assert!(k > 0.0 && k.is_finite());
        for s in [g.contact_position(-0.1), g.contact_position(1.8), f64::NAN] {
            assert!(pair_stiffness(&g, m, s).is_err(), "s = {s}");
        }
        let bad = Material {
            poisson_ratio: 0.5,
            ..m
        };
        assert!(
            ToothPair::new(&g, bad)
                .unwrap_err()
                .to_string()
                .contains("poisson_ratio")
        );
    }
}
