//! Mesh stiffness models k_m(φ), periodic in the mesh phase φ ∈ [0, 1).
//!
//! Phase convention (see `geometry.rs`): a tooth pair enters contact at φ = 0 at the start A
//! of the path of contact and leaves at φ = ε. Two pairs carry the load on [0, ε − 1) (the
//! double zone), one pair on [ε − 1, 1) (the single zone):
//!   k_m(φ) = k_pair(φ) + k_pair(φ + 1)  for φ < ε − 1,   k_m(φ) = k_pair(φ) otherwise,
//! where k_pair(φ) is the stiffness of one pair that entered φ base pitches ago, in contact
//! at `geom.contact_position(φ)` along the line of action.
//!
//! Models: the potential-energy curve (`potential_energy.rs`, [`ToothPair`]), a rectangular
//! wave, a harmonic and a constant stiffness. `docs/stiffness.md` gives every formula and the
//! measured figures.

mod iso6336;
mod potential_energy;
mod quadrature;

pub use iso6336::{Iso6336Stiffness, iso6336_mesh_stiffness};
pub(crate) use potential_energy::Material;
pub use potential_energy::ToothPair;

use crate::geometry::Geometry;
use crate::params::{Compact, ParamError, Params, StiffnessModel};
use std::f64::consts::PI;

/// Intervals of the cubic Hermite table in each contact zone. With 64 the interpolant
/// matches the direct potential-energy evaluation to ~1e-10 relative (see tests).
pub(crate) const INTERVALS_PER_ZONE: usize = 64;
/// The most stiffness zones a model has in one mesh period (double and single contact).
pub(crate) const MAX_ZONES: usize = 2;

/// Figures of the potential-energy curve of the pair (N/m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PotentialEnergySummary {
    /// Mean of k_m over one mesh period.
    pub mean: f64,
    /// Mean of k_m over the double zone [0, ε − 1).
    pub double_zone_mean: f64,
    /// Mean of k_m over the single zone [ε − 1, 1).
    pub single_zone_mean: f64,
    /// k_pair at the start of contact A (the rise of k_m at φ = 0).
    pub entry_pair: f64,
    /// k_pair at the end of contact E (the drop of k_m at φ = ε − 1).
    pub exit_pair: f64,
    /// Largest single-pair stiffness along the path of contact (sampled).
    pub max_pair: f64,
}

#[derive(Debug, Clone)]
enum Curve {
    /// Cubic Hermite pieces c0 + t(c1 + t(c2 + t c3)), t ∈ [0, 1) local to each interval;
    /// first the double zone, then the single zone. `inv_h[z]` = intervals / zone length.
    Tabulated {
        coef: Vec<[f64; 4]>,
        inv_h: [f64; 2],
    },
    Rectangular {
        double: f64,
        single: f64,
    },
    Harmonic {
        mean: f64,
        kappa: f64,
    },
    Constant(f64),
}

/// A mesh-stiffness curve over one mesh period, cheap to evaluate.
#[derive(Debug, Clone)]
pub struct MeshStiffness {
    model: StiffnessModel,
    curve: Curve,
    /// ε − 1: end of the double zone.
    boundary: f64,
    switches: [f64; 2],
    n_switches: usize,
    mean: f64,
    double_mean: f64,
    single_mean: f64,
    min: f64,
    max: f64,
    pe: Option<PotentialEnergySummary>,
    pair: Option<ToothPair>,
}

impl MeshStiffness {
    /// The model selected by `params.stiffness_model`.
    pub fn new(params: &Params, geom: &Geometry) -> Result<Self, ParamError> {
        Self::with_model(params, geom, params.design.stiffness_model)
    }

    /// The potential-energy curve, whatever `params.stiffness_model` says.
    #[cfg(test)]
    pub(crate) fn potential_energy_curve(
        params: &Params,
        geom: &Geometry,
    ) -> Result<Self, ParamError> {
        Self::with_model(params, geom, StiffnessModel::PotentialEnergy)
    }

    /// Builds `model` from `params`: the potential-energy curve is computed only when the
    /// model or a zero ("derive it") parameter needs it.
    pub(crate) fn with_model(
        params: &Params,
        geom: &Geometry,
        model: StiffnessModel,
    ) -> Result<Self, ParamError> {
        check_params(params)?;
        let eps = geom.contact_ratio;
        if !(eps > 1.0 && eps < 2.0) {
            return Err(ParamError::Inconsistent(format!(
                "contact ratio {} is outside (1, 2)",
                Compact(eps)
            )));
        }
        let boundary = eps - 1.0;
        let needs_pe = match model {
            StiffnessModel::PotentialEnergy => true,
            StiffnessModel::Rectangular => {
                params.design.mesh_stiffness_single == 0.0
                    || params.design.mesh_stiffness_double == 0.0
            }
            StiffnessModel::Harmonic | StiffnessModel::Constant => {
                params.design.mesh_stiffness_mean == 0.0
            }
        };
        let pe = if needs_pe {
            Some(PeTable::build(params, geom, INTERVALS_PER_ZONE)?)
        } else {
            None
        };
        let summary = pe.as_ref().map(|t| t.summary);
        let pair = pe.as_ref().map(|t| t.pair.clone());
        let jumps = [0.0, boundary];
        let ms = match model {
            StiffnessModel::PotentialEnergy => {
                let t = pe.expect("built above");
                MeshStiffness {
                    model,
                    boundary,
                    switches: jumps,
                    n_switches: 2,
                    mean: t.summary.mean,
                    double_mean: t.summary.double_zone_mean,
                    single_mean: t.summary.single_zone_mean,
                    min: t.min,
                    max: t.max,
                    pe: summary,
                    pair: pair.clone(),
                    curve: Curve::Tabulated {
                        coef: t.coef,
                        inv_h: t.inv_h,
                    },
                }
            }
            StiffnessModel::Rectangular => {
                let derived = |v: f64, pe_value: fn(&PotentialEnergySummary) -> f64| {
                    if v > 0.0 {
                        (v, false)
                    } else {
                        (pe_value(summary.as_ref().expect("built above")), true)
                    }
                };
                let (double, d_derived) =
                    derived(params.design.mesh_stiffness_double, |s| s.double_zone_mean);
                let (single, s_derived) =
                    derived(params.design.mesh_stiffness_single, |s| s.single_zone_mean);
                // Two pairs in parallel are stiffer than one: a single-zone value above the
                // double-zone value is almost surely swapped inputs, so refuse it.
                if single > double {
                    let how = |d: bool| {
                        if d {
                            "potential-energy zone mean"
                        } else {
                            "given"
                        }
                    };
                    return Err(ParamError::Inconsistent(format!(
                        "mesh_stiffness_single = {} N/m ({}) exceeds mesh_stiffness_double \
                         = {} N/m ({}); the double-contact stiffness must be at least the \
                         single-contact one",
                        Compact(single),
                        how(s_derived),
                        Compact(double),
                        how(d_derived)
                    )));
                }
                MeshStiffness {
                    model,
                    boundary,
                    switches: jumps,
                    n_switches: if single == double { 0 } else { 2 },
                    mean: boundary * double + (1.0 - boundary) * single,
                    double_mean: double,
                    single_mean: single,
                    min: single,
                    max: double,
                    pe: summary,
                    pair: pair.clone(),
                    curve: Curve::Rectangular { double, single },
                }
            }
            StiffnessModel::Harmonic => {
                let mean = mean_or_pe(params, summary.as_ref());
                let kappa = params.design.mesh_stiffness_harmonic_ratio;
                // ∫₀^β cos 2πφ dφ = sin(2πβ)/(2π) = −∫_β^1 cos 2πφ dφ.
                let s = libm::sin(2.0 * PI * boundary) / (2.0 * PI);
                MeshStiffness {
                    model,
                    boundary,
                    switches: jumps,
                    n_switches: 0,
                    mean,
                    double_mean: mean * (1.0 + kappa * s / boundary),
                    single_mean: mean * (1.0 - kappa * s / (1.0 - boundary)),
                    min: mean * (1.0 - kappa),
                    max: mean * (1.0 + kappa),
                    pe: summary,
                    pair: pair.clone(),
                    curve: Curve::Harmonic { mean, kappa },
                }
            }
            StiffnessModel::Constant => {
                let mean = mean_or_pe(params, summary.as_ref());
                MeshStiffness {
                    model,
                    boundary,
                    switches: jumps,
                    n_switches: 0,
                    mean,
                    double_mean: mean,
                    single_mean: mean,
                    min: mean,
                    max: mean,
                    pe: summary,
                    pair: pair.clone(),
                    curve: Curve::Constant(mean),
                }
            }
        };
        for (what, v) in [
            ("mean", ms.mean),
            ("minimum", ms.min),
            ("maximum", ms.max),
            ("double-zone mean", ms.double_mean),
            ("single-zone mean", ms.single_mean),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ParamError::Inconsistent(format!(
                    "the {} mesh stiffness has {what} {} N/m (must be finite and > 0)",
                    model.name(),
                    Compact(v)
                )));
            }
        }
        Ok(ms)
    }

    /// k_m at mesh phase φ (N/m). φ is meant to be in [0, 1); other values are wrapped.
    /// O(1), no allocation; the tabulated curve costs one cubic evaluation.
    #[inline]
    pub fn at(&self, phase: f64) -> f64 {
        match &self.curve {
            Curve::Tabulated { coef, inv_h } => {
                let (c, t, _) = self.piece(coef, inv_h, phase);
                c[0] + t * (c[1] + t * (c[2] + t * c[3]))
            }
            Curve::Rectangular { double, single } => {
                if wrap(phase) < self.boundary {
                    *double
                } else {
                    *single
                }
            }
            Curve::Harmonic { mean, kappa } => mean * (1.0 + kappa * libm::cos(2.0 * PI * phase)),
            Curve::Constant(k) => *k,
        }
    }

    /// The tabulated curve's cubic piece at phase φ (wrapped), the local coordinate t ∈ [0, 1]
    /// on it and the piece's intervals per unit phase.
    #[inline]
    fn piece<'a>(
        &self,
        coef: &'a [[f64; 4]],
        inv_h: &[f64; 2],
        phase: f64,
    ) -> (&'a [f64; 4], f64, f64) {
        let p = wrap(phase);
        let (x, zone) = if p < self.boundary {
            (p, 0)
        } else {
            (p - self.boundary, 1)
        };
        let u = x * inv_h[zone];
        // `as usize` saturates (NaN → 0), and the min keeps u = N on the last piece.
        let i = (u as usize).min(INTERVALS_PER_ZONE - 1);
        (
            &coef[zone * INTERVALS_PER_ZONE + i],
            u - i as f64,
            inv_h[zone],
        )
    }

    /// dk_m/dφ at mesh phase φ (N/m per mesh period): the slope of the same curve as
    /// [`MeshStiffness::at`] (0 for the piecewise-constant models; a jump is not a slope).
    pub fn slope(&self, phase: f64) -> f64 {
        match &self.curve {
            Curve::Tabulated { coef, inv_h } => {
                let (c, t, per_phase) = self.piece(coef, inv_h, phase);
                (c[1] + t * (2.0 * c[2] + t * 3.0 * c[3])) * per_phase
            }
            Curve::Rectangular { .. } | Curve::Constant(_) => 0.0,
            Curve::Harmonic { mean, kappa } => {
                -mean * kappa * 2.0 * PI * libm::sin(2.0 * PI * phase)
            }
        }
    }

    /// The stiffness zones of one mesh period as (start, end) phases: between consecutive
    /// switch phases (the last zone ends at 1), or the whole period for a smooth model.
    /// At most `MAX_ZONES`.
    pub fn zones(&self) -> Vec<(f64, f64)> {
        let s = self.switch_phases();
        if s.is_empty() {
            return vec![(0.0, 1.0)];
        }
        (0..s.len())
            .map(|i| (s[i], s.get(i + 1).copied().unwrap_or(1.0)))
            .collect()
    }

    /// The largest k_m over the zone (start, end), sampled at 256 interior points and just
    /// inside both ends (the curve is smooth inside a zone).
    pub fn zone_max(&self, (start, end): (f64, f64)) -> f64 {
        const SAMPLES: usize = 256;
        let inside = 1e-9 * (end - start);
        (0..SAMPLES)
            .map(|j| start + (end - start) * (j as f64 + 0.5) / SAMPLES as f64)
            .chain([start + inside, end - inside])
            .map(|phase| self.at(phase))
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Sorted phases in [0, 1) where k_m jumps (empty for smooth models): 0 (a pair enters)
    /// and ε − 1 (a pair leaves). At a switch phase `at` returns the value on the right.
    pub fn switch_phases(&self) -> &[f64] {
        &self.switches[..self.n_switches]
    }

    /// Mean over one mesh period (N/m; exact integral of the curve `at` evaluates).
    pub fn mean(&self) -> f64 {
        self.mean
    }

    /// Mean over the double zone [0, ε − 1) (N/m).
    pub fn double_zone_mean(&self) -> f64 {
        self.double_mean
    }

    /// Mean over the single zone [ε − 1, 1) (N/m).
    pub fn single_zone_mean(&self) -> f64 {
        self.single_mean
    }

    /// Smallest and largest k_m over the period (N/m; the tabulated curve is sampled at its
    /// nodes and interval midpoints).
    pub fn min(&self) -> f64 {
        self.min
    }
    pub fn max(&self) -> f64 {
        self.max
    }

    pub fn model(&self) -> StiffnessModel {
        self.model
    }

    /// Figures of the potential-energy curve, when it was computed (always for the
    /// potential-energy model; for the others when a parameter was 0 = "derive").
    pub fn potential_energy(&self) -> Option<&PotentialEnergySummary> {
        self.pe.as_ref()
    }

    /// The single-pair model behind the potential-energy figures (same condition as
    /// [`Self::potential_energy`]): `tooth_pair().stiffness(geom.contact_position(φ))`
    /// is k_pair of a pair that entered φ base pitches ago.
    pub fn tooth_pair(&self) -> Option<&ToothPair> {
        self.pair.as_ref()
    }
}

#[inline]
fn wrap(p: f64) -> f64 {
    if (0.0..1.0).contains(&p) {
        p
    } else {
        let w = p - p.floor();
        // −1e-20 − floor(−1e-20) rounds to 1.0, which is phase 0.
        if w >= 1.0 { 0.0 } else { w }
    }
}

fn mean_or_pe(params: &Params, pe: Option<&PotentialEnergySummary>) -> f64 {
    if params.design.mesh_stiffness_mean > 0.0 {
        params.design.mesh_stiffness_mean
    } else {
        pe.expect("built when the mean is derived").mean
    }
}

/// The stiffness parameters this module reads, checked here too so that a caller that skips
/// `Params::validate` still gets an error instead of NaN.
fn check_params(p: &Params) -> Result<(), ParamError> {
    for (field, v) in [
        ("mesh_stiffness_mean", p.design.mesh_stiffness_mean),
        ("mesh_stiffness_single", p.design.mesh_stiffness_single),
        ("mesh_stiffness_double", p.design.mesh_stiffness_double),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(ParamError::OutOfRange {
                field,
                value: Compact(v).to_string(),
                allowed: "finite and >= 0 (0 = derive from the potential-energy curve)".into(),
            });
        }
    }
    let kappa = p.design.mesh_stiffness_harmonic_ratio;
    if !(kappa.is_finite() && (0.0..1.0).contains(&kappa)) {
        return Err(ParamError::OutOfRange {
            field: "mesh_stiffness_harmonic_ratio",
            value: Compact(kappa).to_string(),
            allowed: "in [0, 1)".into(),
        });
    }
    Ok(())
}

/// A contact zone [start, end) and the stiffness function on it.
type Zone<'a> = (f64, f64, &'a dyn Fn(f64) -> f64);

/// The potential-energy curve tabulated per zone.
struct PeTable {
    pair: ToothPair,
    coef: Vec<[f64; 4]>,
    inv_h: [f64; 2],
    summary: PotentialEnergySummary,
    min: f64,
    max: f64,
}

impl PeTable {
    fn build(params: &Params, geom: &Geometry, intervals: usize) -> Result<PeTable, ParamError> {
        let pair = ToothPair::new(geom, Material::from_params(params))?;
        Self::from_pair(pair, geom, intervals)
    }

    fn from_pair(pair: ToothPair, geom: &Geometry, n: usize) -> Result<PeTable, ParamError> {
        let eps = geom.contact_ratio;
        let beta = eps - 1.0;
        check_terms(&pair, geom)?;
        let kp = |phi: f64| pair.stiffness(geom.contact_position(phi));
        let k_double = |phi: f64| kp(phi) + kp(phi + 1.0);
        // 4th-order central difference. The compliance integrals are analytic in φ (fixed
        // quadrature nodes on a smoothly moving interval), so with δ = 1e-3 the truncation
        // error (~δ⁴) and the round-off (~1e-16/δ) both stay near 1e-12 relative.
        let deriv = |f: &dyn Fn(f64) -> f64, x: f64| {
            let d = 1e-3;
            (8.0 * (f(x + d) - f(x - d)) - (f(x + 2.0 * d) - f(x - 2.0 * d))) / (12.0 * d)
        };
        let zones: [Zone; 2] = [(0.0, beta, &k_double), (beta, 1.0, &kp)];
        let mut coef = Vec::with_capacity(2 * n);
        let mut inv_h = [0.0; 2];
        let mut integral = [0.0; 2];
        let mut min = f64::INFINITY;
        let mut max = f64::NEG_INFINITY;
        for (z, &(a, b, f)) in zones.iter().enumerate() {
            let h = (b - a) / n as f64;
            inv_h[z] = n as f64 / (b - a);
            // Nodes exactly on the zone ends, so each jump is exactly k_pair(A) or k_pair(E).
            let node = |j: usize| if j == n { b } else { a + j as f64 * h };
            let mut y0 = f(node(0));
            let mut m0 = h * deriv(f, node(0));
            for j in 0..n {
                let x1 = node(j + 1);
                let y1 = f(x1);
                let m1 = h * deriv(f, x1);
                let c = [
                    y0,
                    m0,
                    3.0 * (y1 - y0) - 2.0 * m0 - m1,
                    2.0 * (y0 - y1) + m0 + m1,
                ];
                if !c.iter().all(|v| v.is_finite()) {
                    return Err(ParamError::Inconsistent(format!(
                        "the potential-energy mesh stiffness is not finite near phase {}",
                        Compact(x1)
                    )));
                }
                integral[z] += h * (c[0] + c[1] / 2.0 + c[2] / 3.0 + c[3] / 4.0);
                let mid = c[0] + 0.5 * (c[1] + 0.5 * (c[2] + 0.5 * c[3]));
                for v in [y0, mid, y1] {
                    min = min.min(v);
                    max = max.max(v);
                }
                coef.push(c);
                y0 = y1;
                m0 = m1;
            }
        }
        if !potential_energy::positive(min) {
            return Err(ParamError::Inconsistent(format!(
                "the potential-energy mesh stiffness is not positive (minimum {} N/m)",
                Compact(min)
            )));
        }
        let mut max_pair = 0.0f64;
        for j in 0..=200 {
            max_pair = max_pair.max(kp(eps * j as f64 / 200.0));
        }
        let summary = PotentialEnergySummary {
            mean: integral[0] + integral[1],
            double_zone_mean: integral[0] / beta,
            single_zone_mean: integral[1] / (1.0 - beta),
            entry_pair: kp(0.0),
            exit_pair: kp(eps),
            max_pair,
        };
        Ok(PeTable {
            pair,
            coef,
            inv_h,
            summary,
            min,
            max,
        })
    }
}

/// Every compliance term must be finite and non-negative along the path of contact; the
/// Sainsot fit can turn negative far outside the gear bodies it was fitted to.
fn check_terms(pair: &ToothPair, geom: &Geometry) -> Result<(), ParamError> {
    for j in 0..=16 {
        let phi = geom.contact_ratio * j as f64 / 16.0;
        let c = pair.compliance(geom.contact_position(phi));
        for (which, t, f) in [
            ("pinion", c.pinion, &pair.pinion.foundation),
            ("gear", c.gear, &pair.gear.foundation),
        ] {
            for (term, v) in [
                ("bending", t.bending),
                ("shear", t.shear),
                ("axial", t.axial),
                ("fillet-foundation", t.foundation),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(ParamError::Inconsistent(format!(
                        "the {which}'s {term} compliance is {} m/N at phase {phi:.3} (Sainsot \
                         fit: h_fi = r_f/r_bore = {:.3}, θ_f = {:.4} rad); check the bore \
                         diameter and tooth numbers",
                        Compact(v),
                        f.h_fi,
                        f.theta_f
                    )));
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
