//! Matrix exponentials for the Magnus propagators (`varying.rs`): of a 16 × 16 exponent and
//! of Van Loan's block upper triangular exponent [[−Ωᵀ, W], [0, Ω]], by scaling and
//! squaring a Taylor polynomial.
//!
//! Why not nalgebra's `exp()` (Al-Mohy & Higham's Padé scaling and squaring): it treats the
//! 32 × 32 block matrix as full — eight 16 × 16 products per 32 × 32 product where the
//! block triangular structure needs four (the lower left block stays zero) — and spends a
//! third of its time copying the 8 KB matrices between its helper's stages and in the LU
//! solve of the Padé quotient (`perf`: `memmove`, `LU::solve` and the norm estimates were
//! ≈ 45 % of a propagator build). A Taylor polynomial needs no solve, and the structure
//! halves the products; `tests` below check both against nalgebra's to rounding.
//!
//! The method: X is scaled by 2^-s, s the smallest with ‖2^-s X‖₁ ≤ 1/2, the Taylor
//! polynomial of degree 16 is evaluated by Paterson & Stockmeyer's scheme (X², X³, X⁴,
//! then Horner in X⁴: six products), and the result squared s times. The remainder of the
//! scaled polynomial is below Σ_{k>16} θ^k/k! ≈ θ^17/17! = 2e-20 at θ = 1/2, far below
//! rounding (and the squarings amplify it by the condition of the exponential only, as
//! for any scaling-and-squaring method: the exponents here are damped oscillators over at
//! most a sample, ‖X‖₁ of a few units).

use super::{Blocks, M};

/// Bound on ‖2^-s X‖₁ (see the module comment).
const THETA: f64 = 0.5;
/// At most this many squarings (‖X‖₁ ≤ 2^59: far beyond any exponent here; a larger or
/// non-finite norm gives a non-finite result, which the steps report).
const MAX_SQUARINGS: i32 = 60;

/// What the Taylor evaluation needs of a matrix algebra: products, scaled sums, the
/// identity and the 1-norm.
trait Algebra: Sized {
    fn times(&self, other: &Self) -> Self;
    fn scaled(&self, c: f64) -> Self;
    /// self += c · other.
    fn add_scaled(&mut self, other: &Self, c: f64);
    /// self += c · I.
    fn add_identity(&mut self, c: f64);
    fn norm1(&self) -> f64;
}

impl Algebra for M {
    fn times(&self, other: &M) -> M {
        self * other
    }
    fn scaled(&self, c: f64) -> M {
        self * c
    }
    fn add_scaled(&mut self, other: &M, c: f64) {
        self.zip_apply(other, |a, b| *a += c * b);
    }
    fn add_identity(&mut self, c: f64) {
        for i in 0..self.nrows() {
            self[(i, i)] += c;
        }
    }
    fn norm1(&self) -> f64 {
        self.column_iter()
            .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
            .fold(0.0, f64::max)
    }
}

/// [[a, b], [0, e]]: products of block upper triangular matrices stay so, with four block
/// products ([[x.a y.a, x.a y.b + x.b y.e], [0, x.e y.e]]).
impl Algebra for Blocks {
    fn times(&self, other: &Blocks) -> Blocks {
        // By reference: by value, every product would first copy its two 2 KB operands.
        Blocks {
            a: Algebra::times(&self.a, &other.a),
            b: Algebra::times(&self.a, &other.b) + Algebra::times(&self.b, &other.e),
            e: Algebra::times(&self.e, &other.e),
        }
    }
    fn scaled(&self, c: f64) -> Blocks {
        Blocks {
            a: self.a * c,
            b: self.b * c,
            e: self.e * c,
        }
    }
    fn add_scaled(&mut self, other: &Blocks, c: f64) {
        self.a.add_scaled(&other.a, c);
        self.b.add_scaled(&other.b, c);
        self.e.add_scaled(&other.e, c);
    }
    fn add_identity(&mut self, c: f64) {
        self.a.add_identity(c);
        self.e.add_identity(c);
    }
    fn norm1(&self) -> f64 {
        let first = self.a.norm1();
        let second = self
            .b
            .column_iter()
            .zip(self.e.column_iter())
            .map(|(b, e)| b.iter().chain(e.iter()).map(|v| v.abs()).sum::<f64>())
            .fold(0.0, f64::max);
        first.max(second)
    }
}

fn exp_taylor<T: Algebra>(x: &T) -> T {
    let norm = x.norm1();
    if !norm.is_finite() {
        return x.scaled(f64::NAN);
    }
    let squarings = if norm > THETA {
        ((norm / THETA).log2().ceil() as i32).min(MAX_SQUARINGS)
    } else {
        0
    };
    let x1 = x.scaled(0.5f64.powi(squarings));
    let x2 = x1.times(&x1);
    let x3 = x2.times(&x1);
    let x4 = x2.times(&x2);
    let mut c = [1.0; 17];
    for k in 1..17 {
        c[k] = c[k - 1] / k as f64;
    }
    // B_j = c_4j I + c_4j+1 X + c_4j+2 X² + c_4j+3 X³, added onto r.
    let add_block = |r: &mut T, j: usize| {
        r.add_identity(c[4 * j]);
        r.add_scaled(&x1, c[4 * j + 1]);
        r.add_scaled(&x2, c[4 * j + 2]);
        r.add_scaled(&x3, c[4 * j + 3]);
    };
    let mut r = x4.scaled(c[16]);
    add_block(&mut r, 3);
    for j in (0..3).rev() {
        r = r.times(&x4);
        add_block(&mut r, j);
    }
    for _ in 0..squarings {
        r = r.times(&r);
    }
    r
}

/// e^Ω (16 × 16).
pub(super) fn exp(omega: &M) -> M {
    exp_taylor(omega)
}

/// The blocks of exp([[−Ωᵀ, W], [0, Ω]]) (Van Loan's block matrix of a Magnus step).
pub(super) fn exp_van_loan(omega: &M, upper: &M) -> Blocks {
    exp_taylor(&Blocks {
        a: -omega.transpose(),
        b: *upper,
        e: *omega,
    })
}

#[cfg(test)]
pub(super) mod tests {
    use super::super::Big;
    use super::*;

    /// A reproducible pseudo-random matrix with entries in (−1, 1) (xorshift).
    fn random(seed: &mut u64) -> M {
        M::from_fn(|_, _| {
            *seed ^= *seed << 13;
            *seed ^= *seed >> 7;
            *seed ^= *seed << 17;
            (*seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        })
    }

    fn big(omega: &M, upper: &M) -> Big {
        let mut big = Big::zeros();
        big.fixed_view_mut::<16, 16>(0, 0)
            .copy_from(&(-omega.transpose()));
        big.fixed_view_mut::<16, 16>(0, 16).copy_from(upper);
        big.fixed_view_mut::<16, 16>(16, 16).copy_from(omega);
        big
    }

    /// Relative difference of the blocks against nalgebra's exponential of the block matrix.
    pub(in super::super) fn van_loan_error(omega: &M, upper: &M) -> f64 {
        let reference = Blocks::of(&big(omega, upper).exp());
        let ours = exp_van_loan(omega, upper);
        let rel = |a: &M, b: &M| (a - b).amax() / b.amax();
        rel(&ours.a, &reference.a)
            .max(rel(&ours.b, &reference.b))
            .max(rel(&ours.e, &reference.e))
    }

    #[test]
    fn agrees_with_nalgebra_on_random_matrices() {
        let mut seed = 0x9e37_79b9_7f4a_7c15;
        // Norms from well below the scaling threshold (no squaring) to many squarings.
        for size in [0.01, 0.3, 1.0, 3.0, 10.0] {
            for _ in 0..4 {
                let x = random(&mut seed) * (size / 16.0);
                let w = random(&mut seed) * (size / 16.0);
                let reference = x.exp();
                let err = (exp(&x) - reference).amax() / reference.amax();
                assert!(err < 1e-13, "‖X‖ ≈ {size}: {err:e}");
                let err = van_loan_error(&x, &w);
                assert!(err < 1e-13, "‖X‖ ≈ {size}, block: {err:e}");
            }
        }
    }

    #[test]
    fn a_non_finite_exponent_gives_a_non_finite_result() {
        let mut x = M::identity();
        x[(2, 3)] = f64::INFINITY;
        assert!(exp(&x).iter().any(|v| !v.is_finite()));
        x[(2, 3)] = f64::NAN;
        assert!(exp(&x).iter().any(|v| !v.is_finite()));
        let b = exp_van_loan(&M::identity(), &x);
        assert!(b.b.iter().any(|v| !v.is_finite()));
    }
}
