//! Gauss–Legendre quadrature on a finite interval.
//!
//! The tooth-compliance integrands are smooth (analytic) functions of the involute
//! parameter, so a single Gauss–Legendre rule converges spectrally; the nodes are computed
//! once (Newton iteration on the Legendre recurrence) when the stiffness model is built.

use std::f64::consts::PI;

/// An n-point Gauss–Legendre rule on [−1, 1].
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct GaussLegendre {
    nodes: Vec<f64>,
    weights: Vec<f64>,
}

impl GaussLegendre {
    /// The n-point rule (n ≥ 1). Exact for polynomials of degree ≤ 2n − 1.
    pub(crate) fn new(n: usize) -> Self {
        let n = n.max(1);
        let mut nodes = vec![0.0; n];
        let mut weights = vec![0.0; n];
        let nf = n as f64;
        // Roots are symmetric: compute the upper half and mirror.
        for i in 0..n.div_ceil(2) {
            // Tricomi's initial guess is within the basin of the i-th root.
            let mut x = libm::cos(PI * (i as f64 + 0.75) / (nf + 0.5));
            let mut dp = 1.0;
            for _ in 0..100 {
                let (p, d) = legendre_and_derivative(n, x);
                dp = d;
                let dx = p / d;
                x -= dx;
                if dx.abs() < 1e-16 {
                    break;
                }
            }
            // Re-evaluate the derivative at the converged root for the weight.
            let (_, d) = legendre_and_derivative(n, x);
            if d.is_finite() {
                dp = d;
            }
            let w = 2.0 / ((1.0 - x * x) * dp * dp);
            nodes[i] = -x;
            weights[i] = w;
            nodes[n - 1 - i] = x;
            weights[n - 1 - i] = w;
        }
        if n % 2 == 1 {
            // The middle node is exactly 0 (Newton may leave it at ~1e-17).
            nodes[n / 2] = 0.0;
        }
        GaussLegendre { nodes, weights }
    }

    #[cfg(test)]
    pub(crate) fn len(&self) -> usize {
        self.nodes.len()
    }

    /// (node, weight) pairs on [−1, 1].
    pub(crate) fn pairs(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.nodes.iter().copied().zip(self.weights.iter().copied())
    }

    /// ∫ₐᵇ f(x) dx.
    #[cfg(test)]
    pub(crate) fn integrate(&self, a: f64, b: f64, mut f: impl FnMut(f64) -> f64) -> f64 {
        let half = 0.5 * (b - a);
        let mid = 0.5 * (a + b);
        let mut sum = 0.0;
        for (&t, &w) in self.nodes.iter().zip(&self.weights) {
            sum += w * f(mid + half * t);
        }
        sum * half
    }
}

/// P_n(x) and P_n'(x) by the three-term recurrence.
fn legendre_and_derivative(n: usize, x: f64) -> (f64, f64) {
    let mut p0 = 1.0;
    let mut p1 = x;
    for k in 2..=n {
        let kf = k as f64;
        let p2 = ((2.0 * kf - 1.0) * x * p1 - (kf - 1.0) * p0) / kf;
        p0 = p1;
        p1 = p2;
    }
    if n == 0 {
        return (1.0, 0.0);
    }
    let d = n as f64 * (x * p1 - p0) / (x * x - 1.0);
    (p1, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_for_polynomials_up_to_degree_2n_minus_1() {
        for n in [1usize, 2, 5, 8, 24] {
            let q = GaussLegendre::new(n);
            assert_eq!(q.len(), n);
            let wsum: f64 = q.integrate(-1.0, 1.0, |_| 1.0);
            assert!((wsum - 2.0).abs() < 1e-14, "n = {n}: Σw = {wsum}");
            let deg = 2 * n - 1;
            // ∫₀² x^deg dx = 2^(deg+1) / (deg+1)
            let got = q.integrate(0.0, 2.0, |x| x.powi(deg as i32));
            let exact = 2f64.powi(deg as i32 + 1) / (deg as f64 + 1.0);
            assert!(
                ((got - exact) / exact).abs() < 1e-13,
                "n = {n}: {got} vs {exact}"
            );
        }
    }

    #[test]
    fn converges_on_a_smooth_non_polynomial() {
        let q = GaussLegendre::new(16);
        let got = q.integrate(0.0, 1.0, |x| 1.0 / (1.0 + x * x));
        assert!((got - PI / 4.0).abs() < 1e-13, "{got}");
    }
}
