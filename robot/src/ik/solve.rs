//! Stacking tasks and limits into one QP and solving it with clarabel.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};

use super::box_qp::{BoxQp, BoxQpFailure};
use super::{Limit, Task, check_non_negative};
use crate::{KinematicsData, RobotError, RobotModel};

/// Size and constraint sparsity of a QP: `(n, colptr, rowval)`.
type Pattern = (usize, Vec<usize>, Vec<usize>);

/// The configuration coordinates the IK may move, in a fixed order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Controlled {
    dofs: Vec<usize>,
}

impl Controlled {
    /// The named movable joints, in the order given.
    pub fn new(model: &RobotModel, joints: &[&str]) -> Result<Self, RobotError> {
        Ok(Self {
            dofs: joints
                .iter()
                .map(|name| model.dof_of(name))
                .collect::<Result<_, _>>()?,
        })
    }

    /// The Fetch's torso lift and its seven arm joints.
    pub fn fetch_arm(model: &RobotModel) -> Result<Self, RobotError> {
        Self::new(model, &crate::fetch::ARM_JOINTS)
    }

    /// Configuration indices of the controlled joints.
    pub fn dofs(&self) -> &[usize] {
        &self.dofs
    }

    /// Number of controlled joints.
    pub fn len(&self) -> usize {
        self.dofs.len()
    }

    /// Whether no joint is controlled.
    pub fn is_empty(&self) -> bool {
        self.dofs.is_empty()
    }

    /// The columns of a full `(k x n_dof)` matrix that belong to the controlled joints.
    pub fn select_columns(&self, full: &DMatrix<f64>) -> DMatrix<f64> {
        DMatrix::from_fn(full.nrows(), self.dofs.len(), |r, c| {
            full[(r, self.dofs[c])]
        })
    }
}

/// Advances `q` by controlled-joint velocities `v` over `dt_secs`.
pub fn integrate(q: &mut DVector<f64>, controlled: &Controlled, v: &DVector<f64>, dt_secs: f64) {
    for (k, &dof) in controlled.dofs().iter().enumerate() {
        q[dof] += v[k] * dt_secs;
    }
}

/// Which method solves a tick's QP.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum QpMethod {
    /// A tick whose limits are all bounds on single joints (the configuration and velocity
    /// limits) goes to an exact active-set method for bounds; any other goes to clarabel, as
    /// does a bounds-only one the active set cannot finish.
    #[default]
    Auto,
    /// Every tick goes to clarabel's interior-point method.
    Clarabel,
}

/// Solves one differential-IK QP per call.
///
/// Holds the workspaces of both methods. While the problem keeps its size (same tasks and
/// limits), the clarabel solver of the previous tick only gets new numbers, which skips its
/// setup and symbolic factorisation, and the active-set method allocates nothing.
pub struct IkSolver {
    method: QpMethod,
    settings: DefaultSettings<f64>,
    /// Tikhonov regularisation added to the Hessian's diagonal (default 1e-12).
    tikhonov: f64,
    /// The constraint pattern (row indices per column) and size of the cached solver.
    cached: Option<(Pattern, DefaultSolver<f64>)>,
    box_qp: BoxQp,
    /// The last tick's displacement before scaling to a velocity, and its lower bounds.
    dq: Vec<f64>,
    lo: Vec<f64>,
}

impl Default for IkSolver {
    fn default() -> Self {
        Self::new()
    }
}

impl IkSolver {
    /// A solver with quiet clarabel settings: no presolve, no equilibration, no iterative
    /// refinement, tolerances 1e-6, at most 50 iterations.
    pub fn new() -> Self {
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .max_iter(50)
            // An IK tick moves joints by 1e-4–1e-2 rad; 1e-6 tolerances are far below what the
            // next tick corrects, and without iterative refinement a tick takes ~47 µs
            // instead of ~67 µs (see `benches/ik_tick.rs`).
            .equilibrate_enable(false)
            .iterative_refinement_enable(false)
            .tol_gap_abs(1e-6)
            .tol_gap_rel(1e-6)
            .tol_feas(1e-6)
            .build()
            .unwrap_or_default();
        Self {
            method: QpMethod::Auto,
            settings,
            tikhonov: 1e-12,
            cached: None,
            box_qp: BoxQp::default(),
            dq: Vec::new(),
            lo: Vec::new(),
        }
    }

    /// The same solver with every tick solved by `method`.
    pub fn with_method(mut self, method: QpMethod) -> Self {
        self.method = method;
        self
    }

    /// Joint velocities of the controlled joints (rad/s or m/s) that best serve `tasks`
    /// within `limits` over one tick of `dt_secs`.
    ///
    /// `data` must hold the forward kinematics of `q`. An infeasible or failed QP, a non-finite
    /// input or a non-finite result is an error, never NaN.
    #[allow(
        clippy::too_many_arguments,
        reason = "mirrors mink's solve_ik signature"
    )]
    pub fn solve(
        &mut self,
        model: &RobotModel,
        data: &KinematicsData,
        q: &DVector<f64>,
        controlled: &Controlled,
        tasks: &[&dyn Task],
        limits: &[&dyn Limit],
        dt_secs: f64,
    ) -> Result<DVector<f64>, RobotError> {
        if check_non_negative("IK time step", dt_secs)? == 0.0 {
            return Err(RobotError::InvalidParameter {
                what: "IK time step".into(),
                value: dt_secs,
            });
        }
        if !q.iter().all(|v| v.is_finite()) {
            return Err(RobotError::NonFiniteInput {
                what: "IK configuration".into(),
            });
        }
        let n = controlled.len();
        // Cost: the sum of the task objectives.
        let mut hessian = DMatrix::<f64>::identity(n, n) * self.tikhonov;
        let mut linear = DVector::<f64>::zeros(n);
        for task in tasks {
            let objective = task.qp_objective(model, data, q, controlled);
            hessian += objective.hessian;
            linear += objective.linear;
        }
        let Bounds {
            upper,
            lower,
            g,
            h,
            general_rows,
        } = stacked_limits(model, q, controlled, limits, dt_secs);
        if !hessian
            .iter()
            .chain(linear.iter())
            .chain(g.iter())
            .chain(h.iter())
            .all(|v| v.is_finite())
        {
            return Err(RobotError::NonFiniteInput {
                what: "IK problem (task target, error or limit)".into(),
            });
        }

        let mut solved = false;
        if self.method == QpMethod::Auto && general_rows == 0 {
            // The bounds as `-lower ≤ Δq ≤ upper`; `lower` holds each lower bound's magnitude.
            self.lo.clear();
            self.lo.extend(lower.iter().map(|l| -l));
            self.dq.resize(n, 0.0);
            match self.box_qp.solve(
                hessian.as_slice(),
                linear.as_slice(),
                &self.lo,
                &upper,
                &mut self.dq,
            ) {
                Ok(_) => solved = true,
                Err(BoxQpFailure::Infeasible(k)) => {
                    return Err(RobotError::IkFailed {
                        status: format!(
                            "infeasible: the limits of controlled joint {k} admit no displacement"
                        ),
                    });
                }
                Err(BoxQpFailure::Unsolved) => {}
            }
        }
        if !solved {
            let mut dq = std::mem::take(&mut self.dq);
            dq.clear();
            dq.extend_from_slice(&self.solver_for(&hessian, &linear, &g, &h)?.solution.x);
            self.dq = dq;
        }
        // Interior-point solutions meet the bounds only to the solver's tolerance; clamp the
        // per-joint bounds so that position and velocity limits hold exactly.
        let dq = DVector::from_iterator(
            n,
            self.dq
                .iter()
                .enumerate()
                .map(|(k, &x)| x.min(upper[k]).max(-lower[k])),
        );
        if !dq.iter().all(|v| v.is_finite()) {
            return Err(RobotError::IkFailed {
                status: "non-finite solution".into(),
            });
        }
        Ok(dq / dt_secs)
    }

    /// The solver of the QP `min ½ xᵀPx + linearᵀx  s.t.  g x ≤ h`, solved: the cached one with
    /// new data where the sparsity pattern is the same as the last tick's, else a new one.
    fn solver_for(
        &mut self,
        hessian: &DMatrix<f64>,
        linear: &DVector<f64>,
        g: &DMatrix<f64>,
        h: &DVector<f64>,
    ) -> Result<&DefaultSolver<f64>, RobotError> {
        let (n, m) = (hessian.ncols(), g.nrows());
        let p = upper_triangular_csc(hessian);
        let a = sparse_csc(g);
        let cones = [SupportedConeT::NonnegativeConeT(m)];
        let pattern = (n, a.colptr.clone(), a.rowval.clone());
        let reuse = matches!(&self.cached, Some((cached, _)) if *cached == pattern);
        let updated = reuse
            && self.cached.as_mut().is_some_and(|(_, solver)| {
                solver
                    .update_data(&p.nzval, linear.data.as_vec(), &a.nzval, h.data.as_vec())
                    .is_ok()
            });
        if !updated {
            let solver = DefaultSolver::new(
                &p,
                linear.as_slice(),
                &a,
                h.as_slice(),
                if m > 0 { &cones[..] } else { &[] },
                self.settings.clone(),
            )
            .map_err(|e| RobotError::IkFailed {
                status: e.to_string(),
            })?;
            self.cached = Some((pattern, solver));
        }
        let Some((_, solver)) = self.cached.as_mut() else {
            unreachable!("the solver was cached just above")
        };
        solver.solve();
        let status = solver.solution.status;
        if !matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
            return Err(RobotError::IkFailed {
                status: format!("{status:?}"),
            });
        }
        Ok(solver)
    }
}

/// The stacked limit rows of one tick: per-joint bounds `-lower ≤ Δq ≤ upper` (infinite where
/// none) and, as `g Δq ≤ h`, those bounds' finite sides followed by the other rows.
struct Bounds {
    upper: Vec<f64>,
    lower: Vec<f64>,
    g: DMatrix<f64>,
    h: DVector<f64>,
    /// Rows of `g` on more than one joint (after the bounds' rows).
    general_rows: usize,
}

/// The limits' rows at `q` over one tick of `dt_secs`. Rows on a single joint (`±Δq_k ≤ h`,
/// what the configuration and velocity limits give) are merged into one bound per joint and
/// side, which halves the rows clarabel sees; other rows are kept as they are.
fn stacked_limits(
    model: &RobotModel,
    q: &DVector<f64>,
    controlled: &Controlled,
    limits: &[&dyn Limit],
    dt_secs: f64,
) -> Bounds {
    let n = controlled.len();
    let mut upper = vec![f64::INFINITY; n];
    let mut lower = vec![f64::INFINITY; n];
    let mut general: Vec<(Vec<f64>, f64)> = Vec::new();
    for block in limits
        .iter()
        .filter_map(|l| l.qp_inequalities(model, q, controlled, dt_secs))
    {
        for r in 0..block.h.len() {
            let row = block.g.row(r);
            // The joint of a single-joint row, without allocating per row and tick.
            let mut nonzero = (0..n).filter(|&c| row[c] != 0.0);
            match (nonzero.next(), nonzero.next()) {
                (Some(k), None) if row[k] > 0.0 => upper[k] = upper[k].min(block.h[r] / row[k]),
                (Some(k), None) => lower[k] = lower[k].min(block.h[r] / -row[k]),
                _ => general.push((row.iter().copied().collect(), block.h[r])),
            }
        }
    }
    let bounded: Vec<(usize, f64, f64)> = (0..n)
        .flat_map(|k| [(k, 1.0, upper[k]), (k, -1.0, lower[k])])
        .filter(|(_, _, h)| h.is_finite())
        .collect();
    let m = bounded.len() + general.len();
    let mut g = DMatrix::<f64>::zeros(m, n);
    let mut h = DVector::<f64>::zeros(m);
    for (r, (k, sign, bound)) in bounded.iter().enumerate() {
        g[(r, *k)] = *sign;
        h[r] = *bound;
    }
    for (r, (row, bound)) in general.iter().enumerate() {
        let r = r + bounded.len();
        for (c, v) in row.iter().enumerate() {
            g[(r, c)] = *v;
        }
        h[r] = *bound;
    }
    Bounds {
        upper,
        lower,
        g,
        h,
        general_rows: general.len(),
    }
}

/// The full upper triangle of a symmetric matrix in compressed sparse columns, zeros kept so
/// that the pattern depends only on the size.
fn upper_triangular_csc(m: &DMatrix<f64>) -> CscMatrix<f64> {
    let n = m.ncols();
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for c in 0..n {
        for r in 0..=c {
            rowval.push(r);
            nzval.push(0.5 * (m[(r, c)] + m[(c, r)]));
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(n, n, colptr, rowval, nzval)
}

/// A matrix in compressed sparse columns, exact zeros dropped.
fn sparse_csc(m: &DMatrix<f64>) -> CscMatrix<f64> {
    let (rows, cols) = m.shape();
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for c in 0..cols {
        for r in 0..rows {
            if m[(r, c)] != 0.0 {
                rowval.push(r);
                nzval.push(m[(r, c)]);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

/// Runs the IK kinematically (no robot, no physics) from `q_start` towards the pose of
/// `task` for at most `ticks` ticks of `dt_secs`; returns the configuration that reaches it to
/// `tolerance` (position m, orientation rad), or `None`. Used to check a candidate grasp's
/// reachability before moving.
#[allow(
    clippy::too_many_arguments,
    reason = "the IK problem plus the stopping rule"
)]
pub fn reach(
    model: &RobotModel,
    q_start: &DVector<f64>,
    controlled: &Controlled,
    task: &super::FrameTask,
    posture: &dyn Task,
    limits: &[&dyn Limit],
    dt_secs: f64,
    ticks: usize,
    tolerance: (f64, f64),
) -> Option<DVector<f64>> {
    let mut solver = IkSolver::new();
    let mut data = KinematicsData::new(model);
    let mut q = q_start.clone();
    for _ in 0..ticks {
        crate::forward_kinematics(model, &nalgebra::Isometry3::identity(), &q, &mut data);
        let (dp, dr) = task.residual(&data);
        if dp < tolerance.0 && dr < tolerance.1 {
            return Some(q);
        }
        let tasks: [&dyn Task; 2] = [task, posture];
        let v = solver
            .solve(model, &data, &q, controlled, &tasks, limits, dt_secs)
            .ok()?;
        integrate(&mut q, controlled, &v, dt_secs);
    }
    None
}
