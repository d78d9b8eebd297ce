//! Linearised natural frequencies and mode shapes of the pair in permanent contact.
//!
//! [`natural_modes`] linearises the equations of motion of the backlash model the
//! parameters select about the static equilibrium of the loaded pair (teeth in contact, mean
//! mesh stiffness, no transmission error): M Δq̈ + C Δq̇ + K Δq = 0 with
//! K = K_b − ∂Q/∂q, C = C_b − ∂Q/∂q̇, Q the generalised mesh forces (docs/model.md §5, §9).
//! For fixed backlash K = diag(k_px, k_py, 0, k_gx, k_gy, 0) + k̄ g gᵀ with
//! g = (sin α0, cos α0, r_bp, −sin α0, −cos α0, −r_bg). The paper's time-varying form lets
//! the force depend on the motion through ∂(δ − b_t)/∂q but act along the fixed projection
//! ψ, so its K is not symmetric (the force law is not conservative): the modes are the
//! eigenvectors of the non-symmetric problem. The rigid-body rotation (ω = 0) is dropped.
//! With locked bearings only the torsional block remains.
//!
//! [`natural_modes_at`] and [`damped_eigenvalues`] keep the nominal-geometry linearisation
//! (fixed projection g for every backlash model, any mesh stiffness): the integrator's step
//! control and tolerance scaling use them, as a scale of the stiffest and slowest modes.

use crate::model::{Contact, Model, Segment, State};
use nalgebra::{Complex, DMatrix, Schur, SymmetricEigen};
use std::f64::consts::PI;

#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    pub frequency_hz: f64,
    /// Mode shape in (x_p, y_p, θ_p, x_g, y_g, θ_g), mass-normalised (φᵀ M φ = 1).
    pub shape: [f64; 6],
}

/// The pair linearised about its static equilibrium in contact, for the backlash model
/// the parameters select (see the module note): M Δq̈ + C Δq̇ + K Δq = 0 in
/// (x_p, y_p, θ_p, x_g, y_g, θ_g), at the mean mesh stiffness, without transmission error.
#[derive(Debug, Clone)]
pub struct Linearisation {
    /// The static equilibrium it is linearised about (displacements).
    pub equilibrium: [f64; 6],
    /// The contact mode of the equilibrium: the flank that carries the drive torque.
    pub contact: Contact,
    pub mass: DMatrix<f64>,
    pub stiffness: DMatrix<f64>,
    pub damping: DMatrix<f64>,
}

/// Linearises the equations of motion of the selected backlash model about the static
/// equilibrium of the pair loaded by the drive torque (`Model::equilibrium`), teeth in
/// contact, at the mean mesh stiffness k̄ and without transmission error (the latter is an
/// excitation, not part of the free system).
///
/// With f = δ − s b_t the penetration (s = ±1 the loaded flank) and Q = F D(q) the mesh
/// forces for a mesh force F = k̄ f + c_m ḟ of that sign: ∂Q/∂q = k̄ D ∇fᵀ + F ∂D/∂q,
/// ∂Q/∂q̇ = c_m D ∇fᵀ.
pub fn linearise(model: &Model) -> Linearisation {
    let g = &model.geom;
    let k_mean = model.stiffness.mean();
    let seg = Segment {
        t0: 0.0,
        phase0: 0.0,
        zone_end: 1.0,
        zone_start: 0.0,
        angle0: 0.0,
        mesh_freq: 0.0,
        speed: 0.0,
        drive_torque: model.params.operating_point.drive_torque,
        load_torque: model.default_load_torque(),
    };
    let mut y = model.equilibrium(&seg);
    y[6..].fill(0.0);
    // At zero torque the teeth are taken as just closed on the drive flank.
    let (contact, sign) = if seg.drive_torque < 0.0 {
        (Contact::Back, -1.0)
    } else {
        (Contact::Drive, 1.0)
    };
    // (sin, cos) of the transmission error's angle = (0, 0): e = ė = 0.
    let kin = |y: &State| model.kinematics_with_ste(0.0, y, &seg, (0.0, 0.0));
    // ∇f from the model's own rates: δ̇ and ḃ_t are the exact derivatives of δ and b_t
    // along the velocities (docs/model.md §4), so unit velocities give the gradient.
    let mut grad_f = [0.0; 6];
    for (j, gj) in grad_f.iter_mut().enumerate() {
        let mut v = y;
        v[6 + j] = 1.0;
        let k = kin(&v);
        *gj = k.delta_rate - sign * k.backlash_rate;
    }
    // D = ∂Q/∂F: Q is linear in a mesh force of one sign (the consistent variant's radial
    // part is |F| ∂b_t/∂q).
    let direction = |y: &State| model.generalized_forces(&kin(y), sign).map(|x| sign * x);
    let d0 = direction(&y);
    // In equilibrium the mesh force balances the drive torque exactly (I_p θ̈_p = 0 =
    // −F r_bp + T_p).
    let force = seg.drive_torque / g.r_bp;
    // ∂D/∂q: the force direction turns with the centre line (ψ, α). F ∂D/∂q is of the order
    // F / (k̄ a0) ≈ 1e-5 of the k̄ term at the defaults, so central differences (relative
    // error ~ (h/a0)²) are ample.
    let h = 1e-6 * g.a0;
    let mut turn = [[0.0; 6]; 6];
    for j in 0..6 {
        let (mut plus, mut minus) = (y, y);
        plus[j] += h;
        minus[j] -= h;
        let (dp, dm) = (direction(&plus), direction(&minus));
        for (i, row) in turn.iter_mut().enumerate() {
            row[j] = (dp[i] - dm[i]) / (2.0 * h);
        }
    }
    let masses = [
        model.mass_p,
        model.mass_p,
        model.inertia_p,
        model.mass_g,
        model.mass_g,
        model.inertia_g,
    ];
    let mass = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&masses));
    let mut stiffness = DMatrix::from_fn(6, 6, |i, j| {
        -(d0[i] * k_mean * grad_f[j] + force * turn[i][j])
    });
    let mut damping = DMatrix::from_fn(6, 6, |i, j| -(d0[i] * model.mesh_damping * grad_f[j]));
    for (j, &i) in [0usize, 1, 3, 4].iter().enumerate() {
        stiffness[(i, i)] += model.bearing_k[j];
        damping[(i, i)] += model.bearing_c[j];
    }
    let mut equilibrium = [0.0; 6];
    equilibrium.copy_from_slice(&y[..6]);
    Linearisation {
        equilibrium,
        contact,
        mass,
        stiffness,
        damping,
    }
}

/// ∂δ/∂q at the nominal geometry (ψ = α0).
fn mesh_gradient(model: &Model) -> [f64; 6] {
    let g = &model.geom;
    let (s, c) = libm::sincos(g.alpha0);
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
    if model.params.design.bearings_locked {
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

/// Natural modes of the selected model linearised about its static equilibrium
/// ([`linearise`]), ascending in frequency, without the rigid-body rotation. Undamped:
/// the frequencies are those of M Δq̈ + K Δq = 0.
pub fn natural_modes(model: &Model) -> Vec<Mode> {
    let lin = linearise(model);
    modes_of(&lin.mass, &lin.stiffness, &active_dofs(model))
}

/// Natural modes of the nominal-geometry linearisation (fixed projection g for every
/// backlash model) at mesh stiffness `mesh_stiffness`: the scale the integrator's step
/// control uses (see the module note), ascending in frequency.
pub fn natural_modes_at(model: &Model, mesh_stiffness: f64) -> Vec<Mode> {
    let (mass, stiffness, _) = linearised_matrices(model, mesh_stiffness);
    modes_of(&mass, &stiffness, &active_dofs(model))
}

/// Modes of M q̈ + K q = 0 over the degrees of freedom `dofs`, ascending in frequency,
/// without zero (rigid-body) eigenvalues.
fn modes_of(mass: &DMatrix<f64>, stiffness: &DMatrix<f64>, dofs: &[usize]) -> Vec<Mode> {
    let n = dofs.len();
    let inv_sqrt_m: Vec<f64> = dofs.iter().map(|&i| 1.0 / mass[(i, i)].sqrt()).collect();
    let a = DMatrix::from_fn(n, n, |r, c| {
        inv_sqrt_m[r] * stiffness[(dofs[r], dofs[c])] * inv_sqrt_m[c]
    });
    let scale = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let asymmetry = (0..n)
        .flat_map(|r| (0..n).map(move |c| (r, c)))
        .fold(0.0f64, |m, (r, c)| m.max((a[(r, c)] - a[(c, r)]).abs()));
    // A conservative force law has a symmetric K (the Hessian of the elastic energy; the
    // differenced turning term and the scaling leave rounding-level asymmetry): the
    // symmetric problem, with orthogonal modes (SymmetricEigen reads the lower triangle).
    // The paper's time-varying form is not conservative. (Non-finite entries take the
    // symmetric path, as before there was a non-symmetric one.)
    let symmetric = !matches!(
        asymmetry.partial_cmp(&(1e-9 * scale)),
        Some(std::cmp::Ordering::Greater)
    );
    let mut modes = if symmetric {
        symmetric_modes(a, &inv_sqrt_m, dofs)
    } else {
        general_modes(&a, &inv_sqrt_m, dofs)
    };
    modes.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    modes
}

/// Shape in all six coordinates from a vector v over `dofs` (v = M^{1/2} φ).
fn shape_of(v: impl Fn(usize) -> f64, inv_sqrt_m: &[f64], dofs: &[usize]) -> [f64; 6] {
    let mut shape = [0.0; 6];
    for (r, &i) in dofs.iter().enumerate() {
        shape[i] = v(r) * inv_sqrt_m[r];
    }
    shape
}

fn symmetric_modes(a: DMatrix<f64>, inv_sqrt_m: &[f64], dofs: &[usize]) -> Vec<Mode> {
    let eig = SymmetricEigen::new(a);
    // Rigid-body threshold relative to the largest eigenvalue.
    let lambda_max = eig.eigenvalues.iter().cloned().fold(0.0, f64::max);
    (0..dofs.len())
        .filter(|&k| eig.eigenvalues[k] > 1e-9 * lambda_max)
        .map(|k| Mode {
            frequency_hz: eig.eigenvalues[k].sqrt() / (2.0 * PI),
            shape: shape_of(|r| eig.eigenvectors[(r, k)], inv_sqrt_m, dofs),
        })
        .collect()
}

/// Modes of a non-symmetric problem: eigenvalues μ of A = M^{-1/2} K M^{-1/2} (bounded
/// Schur iteration), the frequency Re √μ / 2π of the oscillation e^{i√μ t}, and as shape the
/// real part of a null vector of A − μ I (the smallest singular vector; for μ repeated k
/// times the k smallest, which span its eigenspace). One of each conjugate pair; μ with
/// Re √μ ≈ 0 (rigid body, or a static divergence that the linearisation would predict)
/// are no vibration modes and are dropped.
fn general_modes(a: &DMatrix<f64>, inv_sqrt_m: &[f64], dofs: &[usize]) -> Vec<Mode> {
    let n = dofs.len();
    let Some(schur) = Schur::try_new(a.clone(), f64::EPSILON, 1000 * n) else {
        return vec![];
    };
    let mut mu: Vec<Complex<f64>> = schur
        .complex_eigenvalues()
        .iter()
        .copied()
        .filter(|m| m.im >= 0.0)
        .collect();
    let mu_max = mu.iter().fold(0.0f64, |m, x| m.max(x.norm()));
    mu.retain(|m| m.norm() > 1e-9 * mu_max && m.sqrt().re > 1e-6 * mu_max.sqrt());
    mu.sort_by(|x, y| x.re.total_cmp(&y.re));
    let complex_a = a.map(|x| Complex::new(x, 0.0));
    let mut modes = Vec::with_capacity(mu.len());
    for (k, &m) in mu.iter().enumerate() {
        // Position of m among the eigenvalues equal to it (within rounding).
        let same = |x: &Complex<f64>| (x - m).norm() <= 1e-8 * mu_max;
        let rank = mu[..k].iter().filter(|x| same(x)).count();
        let shifted = &complex_a - DMatrix::from_diagonal_element(n, n, m);
        let Some(svd) = nalgebra::SVD::try_new(shifted, false, true, f64::EPSILON, 1000 * n) else {
            continue;
        };
        let Some(v_t) = svd.v_t else { continue };
        // Singular values are sorted in descending order: the last rows span the null space.
        let row = n - 1 - rank.min(n - 1);
        let v: Vec<Complex<f64>> = (0..n).map(|c| v_t[(row, c)].conj()).collect();
        // Rotate the phase so that the largest component is real, then keep the real part.
        let big = (0..n)
            .max_by(|&x, &y| v[x].norm().total_cmp(&v[y].norm()))
            .unwrap_or(0);
        let phase = v[big].conj() / v[big].norm().max(f64::MIN_POSITIVE);
        let re: Vec<f64> = v.iter().map(|c| (c * phase).re).collect();
        let norm = re.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm.is_nan() || norm <= 0.0 {
            continue;
        }
        modes.push(Mode {
            frequency_hz: m.sqrt().re / (2.0 * PI),
            shape: shape_of(|r| re[r] / norm, inv_sqrt_m, dofs),
        });
    }
    modes
}
