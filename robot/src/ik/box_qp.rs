//! An exact primal active-set solver for the QP with bounds only,
//!
//! ```text
//! min_x  ½ xᵀ P x + cᵀ x   s.t.  lo ≤ x ≤ hi,
//! ```
//!
//! with `P` symmetric positive definite. This is what an IK tick is when every limit row acts
//! on one joint (the configuration and velocity limits): a handful of variables, a bound on
//! each side. Each iteration solves the unconstrained problem on the free joints with a
//! Cholesky factorisation, then either steps to the first bound it meets (which joins the
//! active set) or, at the face's optimum, releases the bound with the most negative
//! multiplier. It ends when every multiplier is non-negative: the KKT conditions hold to
//! rounding, so the answer is the QP's optimum, not an approximation to a tolerance.
//!
//! The solver owns its workspace: after the first call of a size it does not allocate.

/// Where a variable stands in the active set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Side {
    Free,
    Lower,
    Upper,
}

/// Why the active-set method gave no answer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum BoxQpFailure {
    /// Variable `k` has `lo > hi`: no point satisfies the bounds.
    Infeasible(usize),
    /// The reduced Hessian was not positive definite, or the iteration cap was reached; a
    /// general solver should take the problem.
    Unsolved,
}

/// Reusable buffers of [`BoxQp::solve`].
#[derive(Clone, Debug, Default)]
pub(super) struct BoxQp {
    side: Vec<Side>,
    free: Vec<usize>,
    /// The reduced Hessian, then its Cholesky factor, `free.len()²` row-major.
    factor: Vec<f64>,
    rhs: Vec<f64>,
}

impl BoxQp {
    /// Solves the QP into `x` (length `n`). `p` is `n × n` column-major; infinite bounds are
    /// allowed. Returns the number of iterations.
    pub fn solve(
        &mut self,
        p: &[f64],
        c: &[f64],
        lo: &[f64],
        hi: &[f64],
        x: &mut [f64],
    ) -> Result<usize, BoxQpFailure> {
        let n = c.len();
        debug_assert!(p.len() == n * n && lo.len() == n && hi.len() == n && x.len() == n);
        // NaN bounds are infeasible too.
        if let Some(k) = (0..n).find(|&k| lo[k].partial_cmp(&hi[k]).is_none_or(|o| o.is_gt())) {
            return Err(BoxQpFailure::Infeasible(k));
        }
        let pij = |i: usize, j: usize| 0.5 * (p[i + j * n] + p[j + i * n]);
        // Start from the feasible point nearest the origin, every variable free but the
        // pinned ones (lo = hi).
        self.side.clear();
        for k in 0..n {
            x[k] = 0.0_f64.clamp(lo[k], hi[k]);
            self.side.push(if lo[k] == hi[k] {
                Side::Upper
            } else {
                Side::Free
            });
        }
        // A strictly convex QP visits each active set at most once; 4n + 8 iterations is
        // far beyond what the problems of an IK tick need (2–6).
        let cap = 4 * n + 8;
        for iteration in 1..=cap {
            self.free.clear();
            self.free
                .extend((0..n).filter(|&k| self.side[k] == Side::Free));
            let m = self.free.len();
            // The reduced system P_FF y = -(c_F + P_FA x_A).
            self.factor.clear();
            self.rhs.clear();
            for &i in &self.free {
                self.factor.extend(self.free.iter().map(|&j| pij(i, j)));
                let fixed: f64 = (0..n)
                    .filter(|&j| self.side[j] != Side::Free)
                    .map(|j| pij(i, j) * x[j])
                    .sum();
                self.rhs.push(-(c[i] + fixed));
            }
            if !cholesky_solve(&mut self.factor, &mut self.rhs, m) {
                return Err(BoxQpFailure::Unsolved);
            }
            // Step from x towards the face's optimum y, stopping at the first bound.
            let mut step = 1.0;
            let mut blocking = None;
            for (r, &k) in self.free.iter().enumerate() {
                let d = self.rhs[r] - x[k];
                let (limit, side) = if d > 0.0 {
                    ((hi[k] - x[k]) / d, Side::Upper)
                } else if d < 0.0 {
                    ((lo[k] - x[k]) / d, Side::Lower)
                } else {
                    continue;
                };
                if limit < step {
                    step = limit.max(0.0);
                    blocking = Some((k, side));
                }
            }
            for (r, &k) in self.free.iter().enumerate() {
                x[k] = if step == 1.0 {
                    self.rhs[r]
                } else {
                    x[k] + step * (self.rhs[r] - x[k])
                }
                .clamp(lo[k], hi[k]);
            }
            if let Some((k, side)) = blocking {
                x[k] = if side == Side::Upper { hi[k] } else { lo[k] };
                self.side[k] = side;
                continue;
            }
            // At the face's optimum: a bound whose multiplier is negative is released. The
            // multiplier of an upper bound is -∂f/∂x_k, of a lower bound +∂f/∂x_k.
            let mut release = None;
            let mut worst = 0.0;
            for k in 0..n {
                if self.side[k] == Side::Free || lo[k] == hi[k] {
                    continue;
                }
                let gradient: f64 = c[k] + (0..n).map(|j| pij(k, j) * x[j]).sum::<f64>();
                let multiplier = if self.side[k] == Side::Upper {
                    -gradient
                } else {
                    gradient
                };
                // Rounding makes a multiplier that should be zero come out as ±1e-17; only a
                // clearly negative one is released, so that no bound is released and met
                // again forever.
                let scale = 1e-12 * (1.0 + c[k].abs() + pij(k, k) * x[k].abs());
                if multiplier < -scale && multiplier < worst {
                    worst = multiplier;
                    release = Some(k);
                }
            }
            match release {
                Some(k) => self.side[k] = Side::Free,
                None => return Ok(iteration),
            }
        }
        Err(BoxQpFailure::Unsolved)
    }
}

/// Solves `A y = b` in place for a symmetric positive definite `m × m` row-major `a`: `a`
/// becomes its Cholesky factor, `b` becomes `y`. False where `a` is not positive definite.
fn cholesky_solve(a: &mut [f64], b: &mut [f64], m: usize) -> bool {
    for j in 0..m {
        let mut d = a[j * m + j];
        for k in 0..j {
            d -= a[j * m + k] * a[j * m + k];
        }
        // Not positive definite, or NaN.
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        a[j * m + j] = d;
        for i in (j + 1)..m {
            let mut s = a[i * m + j];
            for k in 0..j {
                s -= a[i * m + k] * a[j * m + k];
            }
            a[i * m + j] = s / d;
        }
    }
    // L z = b, then Lᵀ y = z.
    for i in 0..m {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i * m + k] * b[k];
        }
        b[i] = s / a[i * m + i];
    }
    for i in (0..m).rev() {
        let mut s = b[i];
        for k in (i + 1)..m {
            s -= a[k * m + i] * b[k];
        }
        b[i] = s / a[i * m + i];
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The objective at `x`.
    fn objective(p: &[f64], c: &[f64], x: &[f64]) -> f64 {
        let n = c.len();
        let mut f = 0.0;
        for i in 0..n {
            f += c[i] * x[i];
            for j in 0..n {
                f += 0.5 * x[i] * p[i + j * n] * x[j];
            }
        }
        f
    }

    /// A random positive definite `P = BᵀB + εI` and a random problem around it.
    fn random_problem(rng: &mut ChaCha8Rng, n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
        let b: Vec<f64> = (0..n * n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut p = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                p[i + j * n] = (0..n).map(|k| b[k + i * n] * b[k + j * n]).sum::<f64>()
                    + if i == j { 1e-3 } else { 0.0 };
            }
        }
        let c: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
        let mut lo = Vec::new();
        let mut hi = Vec::new();
        for _ in 0..n {
            let a: f64 = rng.random_range(-1.0..0.5);
            let w: f64 = rng.random_range(0.0..1.0);
            // Now and then an unbounded side or a pinned variable.
            match rng.random_range(0..10) {
                0 => (lo.push(f64::NEG_INFINITY), hi.push(a + w)),
                1 => (lo.push(a), hi.push(f64::INFINITY)),
                2 => (lo.push(a), hi.push(a)),
                _ => (lo.push(a), hi.push(a + w)),
            };
        }
        (p, c, lo, hi)
    }

    /// Every active pattern tried: the best feasible stationary point of any face.
    fn brute_force(p: &[f64], c: &[f64], lo: &[f64], hi: &[f64]) -> f64 {
        let n = c.len();
        let mut best = f64::INFINITY;
        for code in 0..3usize.pow(n as u32) {
            let sides: Vec<usize> = (0..n).map(|k| (code / 3usize.pow(k as u32)) % 3).collect();
            let mut x = vec![0.0; n];
            let mut ok = true;
            for k in 0..n {
                match sides[k] {
                    1 => x[k] = lo[k],
                    2 => x[k] = hi[k],
                    _ => {}
                }
                ok &= x[k].is_finite();
            }
            if !ok {
                continue;
            }
            let free: Vec<usize> = (0..n).filter(|&k| sides[k] == 0).collect();
            let m = free.len();
            let mut a = Vec::new();
            let mut b = Vec::new();
            for &i in &free {
                a.extend(free.iter().map(|&j| p[i + j * n]));
                let fixed: f64 = (0..n)
                    .filter(|&j| sides[j] != 0)
                    .map(|j| p[i + j * n] * x[j])
                    .sum();
                b.push(-(c[i] + fixed));
            }
            if !cholesky_solve(&mut a, &mut b, m) {
                continue;
            }
            for (r, &k) in free.iter().enumerate() {
                x[k] = b[r];
            }
            if (0..n).all(|k| x[k] >= lo[k] - 1e-12 && x[k] <= hi[k] + 1e-12) {
                best = best.min(objective(p, c, &x));
            }
        }
        best
    }

    #[test]
    fn finds_the_optimum_of_every_random_problem() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut qp = BoxQp::default();
        for trial in 0..400 {
            let n = 1 + trial % 6;
            let (p, c, lo, hi) = random_problem(&mut rng, n);
            let mut x = vec![0.0; n];
            let iterations = qp
                .solve(&p, &c, &lo, &hi, &mut x)
                .unwrap_or_else(|e| panic!("trial {trial}: {e:?}"));
            assert!(iterations <= 4 * n + 8);
            for k in 0..n {
                assert!(
                    lo[k] <= x[k] && x[k] <= hi[k],
                    "trial {trial}: x[{k}] out of bounds"
                );
            }
            let f = objective(&p, &c, &x);
            let best = brute_force(&p, &c, &lo, &hi);
            assert!(
                (f - best).abs() <= 1e-9 * (1.0 + best.abs()),
                "trial {trial}: active set {f}, brute force {best}"
            );
        }
    }

    #[test]
    fn crossed_bounds_are_infeasible_and_an_indefinite_hessian_is_unsolved() {
        let mut qp = BoxQp::default();
        let mut x = [0.0; 2];
        let identity = [1.0, 0.0, 0.0, 1.0];
        assert_eq!(
            qp.solve(&identity, &[0.0, 0.0], &[0.0, 1.0], &[1.0, 0.5], &mut x),
            Err(BoxQpFailure::Infeasible(1))
        );
        assert_eq!(
            qp.solve(
                &identity,
                &[0.0, 0.0],
                &[0.0, f64::NAN],
                &[1.0, 1.0],
                &mut x
            ),
            Err(BoxQpFailure::Infeasible(1))
        );
        let saddle = [1.0, 0.0, 0.0, -1.0];
        assert_eq!(
            qp.solve(&saddle, &[0.0, 0.0], &[-1.0, -1.0], &[1.0, 1.0], &mut x),
            Err(BoxQpFailure::Unsolved)
        );
    }
}
