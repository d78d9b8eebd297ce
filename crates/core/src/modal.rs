//! Linearised natural frequencies and mode shapes of the pair in permanent contact.
//!
//! M q̈ + K q = 0 with M = diag(m_p, m_p, I_p, m_g, m_g, I_g) and
//! K = diag(k_px, k_py, 0, k_gx, k_gy, 0) + k̄ g gᵀ, g = ∂δ/∂q at the nominal geometry
//! (ψ = α0): g = (sin α0, cos α0, r_bp, −sin α0, −cos α0, −r_bg). Solved as the symmetric
//! problem M^{-1/2} K M^{-1/2} v = ω² v (nalgebra). The rigid-body rotation (ω = 0) is
//! dropped. With locked bearings only the torsional block remains.

use crate::model::Model;
use nalgebra::{Complex, DMatrix, Schur, SymmetricEigen};
use std::f64::consts::PI;

#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    pub frequency_hz: f64,
    /// Mode shape in (x_p, y_p, θ_p, x_g, y_g, θ_g), mass-normalised (φᵀ M φ = 1).
    pub shape: [f64; 6],
}

/// Mass and stiffness matrices of the linearised model (6×6), at the mean mesh stiffness.
pub fn mass_stiffness(model: &Model) -> (DMatrix<f64>, DMatrix<f64>) {
    let (mass, stiffness, _) = linearised_matrices(model, model.stiffness.mean());
    (mass, stiffness)
}

/// ∂δ/∂q at the nominal geometry (ψ = α0).
fn mesh_gradient(model: &Model) -> [f64; 6] {
    let g = &model.geom;
    let (s, c) = g.alpha0.sin_cos();
    [s, c, g.r_bp, -s, -c, -g.r_bg]
}

/// Mass, stiffness and damping matrices (6×6) of the pair linearised in permanent contact
/// at mesh stiffness `mesh_stiffness`: mesh spring and damper along g = ∂δ/∂q, bearings on
/// the diagonal.
fn linearised_matrices(
    model: &Model,
    mesh_stiffness: f64,
) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let grad = mesh_gradient(model);
    let masses = [
        model.mass_p,
        model.mass_p,
        model.inertia_p,
        model.mass_g,
        model.mass_g,
        model.inertia_g,
    ];
    let mass = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&masses));
    let mut stiffness = DMatrix::from_fn(6, 6, |i, j| mesh_stiffness * grad[i] * grad[j]);
    let mut damping = DMatrix::from_fn(6, 6, |i, j| model.mesh_damping * grad[i] * grad[j]);
    for (j, &i) in [0usize, 1, 3, 4].iter().enumerate() {
        stiffness[(i, i)] += model.bearing_k[j];
        damping[(i, i)] += model.bearing_c[j];
    }
    (mass, stiffness, damping)
}

/// The degrees of freedom that move: all six, or the two rotations θ_p, θ_g with locked
/// bearings.
fn active_dofs(model: &Model) -> Vec<usize> {
    if model.params.bearings_locked {
        vec![2, 5]
    } else {
        (0..6).collect()
    }
}

/// Eigenvalues λ (1/s) of the linearised first-order system in permanent contact at mesh
/// stiffness `mesh_stiffness`, with the mesh and bearing damping: the rates the integrator
/// meets (Re λ < 0 decay, Im λ oscillation). Includes the rigid-body pair at 0. With locked
/// bearings only the torsional block. None when the iteration does not converge (for
/// non-finite or wildly scaled parameters).
pub fn damped_eigenvalues(model: &Model, mesh_stiffness: f64) -> Option<Vec<Complex<f64>>> {
    let (mass, stiffness, damping) = linearised_matrices(model, mesh_stiffness);
    let dofs = active_dofs(model);
    let n = dofs.len();
    // x = (q, q̇): A = [[0, I], [−M⁻¹K, −M⁻¹C]].
    let a = DMatrix::from_fn(2 * n, 2 * n, |r, c| {
        if r < n {
            if c == n + r { 1.0 } else { 0.0 }
        } else {
            let (i, inv_m) = (dofs[r - n], 1.0 / mass[(dofs[r - n], dofs[r - n])]);
            if c < n {
                -inv_m * stiffness[(i, dofs[c])]
            } else {
                -inv_m * damping[(i, dofs[c - n])]
            }
        }
    });
    if !a.iter().all(|v| v.is_finite()) {
        return None;
    }
    // Bounded iteration: nalgebra's unbounded default never returns on some inputs.
    let schur = Schur::try_new(a, f64::EPSILON, 1000 * n)?;
    let eigenvalues: Vec<Complex<f64>> = schur.complex_eigenvalues().iter().copied().collect();
    eigenvalues
        .iter()
        .all(|l| l.re.is_finite() && l.im.is_finite())
        .then_some(eigenvalues)
}

/// Natural modes at the mean mesh stiffness, ascending in frequency, without the
/// rigid-body rotation.
pub fn natural_modes(model: &Model) -> Vec<Mode> {
    natural_modes_at(model, model.stiffness.mean())
}

/// Natural modes as `natural_modes`, linearised at mesh stiffness `mesh_stiffness`.
pub fn natural_modes_at(model: &Model, mesh_stiffness: f64) -> Vec<Mode> {
    let (mass, stiffness, _) = linearised_matrices(model, mesh_stiffness);
    let dofs = active_dofs(model);
    let n = dofs.len();
    let inv_sqrt_m: Vec<f64> = dofs.iter().map(|&i| 1.0 / mass[(i, i)].sqrt()).collect();
    let a = DMatrix::from_fn(n, n, |r, c| {
        inv_sqrt_m[r] * stiffness[(dofs[r], dofs[c])] * inv_sqrt_m[c]
    });
    let eig = SymmetricEigen::new(a);
    // Rigid-body threshold relative to the largest eigenvalue.
    let lambda_max = eig.eigenvalues.iter().cloned().fold(0.0, f64::max);
    let mut modes: Vec<Mode> = (0..n)
        .filter(|&k| eig.eigenvalues[k] > 1e-9 * lambda_max)
        .map(|k| {
            let mut shape = [0.0; 6];
            for (r, &i) in dofs.iter().enumerate() {
                shape[i] = eig.eigenvectors[(r, k)] * inv_sqrt_m[r];
            }
            Mode {
                frequency_hz: eig.eigenvalues[k].sqrt() / (2.0 * PI),
                shape,
            }
        })
        .collect();
    modes.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    modes
}
