//! The `clarabel` back end: built once with the QP's final sparsity
//! (presolve, zero dropping and chordal decomposition off, so every update
//! is accepted), then updated in place with `update_P/A/q/b`.

use super::dense::{Qp, QpBackend};
use crate::qp::QpStatus;
use crate::settings::ClarabelSettings;
use alloc::{string::String, vec::Vec};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT, ZeroConeT,
};

/// `clarabel` on a [`Qp`].
pub struct ClarabelBackend {
    solver: DefaultSolver<f64>,
    p_values: Vec<f64>,
    a_values: Vec<f64>,
    p_pattern: Vec<(usize, usize)>,
    a_pattern: Vec<(usize, usize)>,
    // clarabel takes vector updates as `Vec`s only.
    q: Vec<f64>,
    b: Vec<f64>,
    settings: DefaultSettings<f64>,
}

fn csc(rows: usize, cols: usize, pattern: &[(usize, usize)], values: &[f64]) -> CscMatrix<f64> {
    let mut colptr = vec![0usize; cols + 1];
    for &(_, c) in pattern {
        colptr[c + 1] += 1;
    }
    for c in 0..cols {
        colptr[c + 1] += colptr[c];
    }
    let rowval = pattern.iter().map(|&(r, _)| r).collect();
    CscMatrix::new(rows, cols, colptr, rowval, values.to_vec())
}

/// clarabel's settings for RTI QPs: the structure kept for in-place
/// updates (presolve and zero dropping off), the tolerances as asked.
fn clarabel_settings(s: &ClarabelSettings) -> Result<DefaultSettings<f64>, String> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(s.tolerance)
        .tol_gap_rel(s.tolerance)
        .tol_feas(s.tolerance)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .max_iter(s.max_iterations)
        .build()
        .map_err(|e| format!("clarabel refused the settings: {e:?}"))
}

impl ClarabelBackend {
    /// Creates the solver for `qp`'s dimensions and pattern, with its current values.
    pub fn new(qp: &Qp, settings: &ClarabelSettings) -> Result<Self, String> {
        let settings = clarabel_settings(settings)?;
        let kept = settings.clone();
        let p_values: Vec<f64> = qp.p_pattern.iter().map(|&(r, c)| qp.p[(r, c)]).collect();
        let a_values: Vec<f64> = qp.a_pattern.iter().map(|&(r, c)| qp.a[(r, c)]).collect();
        let p = csc(qp.n, qp.n, &qp.p_pattern, &p_values);
        let a = csc(qp.m(), qp.n, &qp.a_pattern, &a_values);
        let mut cones: Vec<SupportedConeT<f64>> = Vec::new();
        if qp.m_eq > 0 {
            cones.push(ZeroConeT(qp.m_eq));
        }
        if qp.m() > qp.m_eq {
            cones.push(NonnegativeConeT(qp.m() - qp.m_eq));
        }
        let solver = DefaultSolver::new(&p, qp.q.as_slice(), &a, qp.b.as_slice(), &cones, settings)
            .map_err(|e| format!("clarabel refused the QP: {e:?}"))?;
        Ok(ClarabelBackend {
            solver,
            p_values,
            a_values,
            p_pattern: qp.p_pattern.clone(),
            a_pattern: qp.a_pattern.clone(),
            q: qp.q.as_slice().to_vec(),
            b: qp.b.as_slice().to_vec(),
            settings: kept,
        })
    }
}

impl QpBackend for ClarabelBackend {
    fn update_matrices(&mut self, qp: &Qp) {
        for (v, &(r, c)) in self.p_values.iter_mut().zip(&self.p_pattern) {
            *v = qp.p[(r, c)];
        }
        for (v, &(r, c)) in self.a_values.iter_mut().zip(&self.a_pattern) {
            *v = qp.a[(r, c)];
        }
        // Updates fail only if the structure was changed at setup, which the
        // settings above rule out.
        let _ = self.solver.update_P(&self.p_values);
        let _ = self.solver.update_A(&self.a_values);
    }

    fn solve(&mut self, qp: &Qp) -> QpStatus {
        self.q.copy_from_slice(qp.q.as_slice());
        self.b.copy_from_slice(qp.b.as_slice());
        let _ = self.solver.update_q(&self.q);
        let _ = self.solver.update_b(&self.b);
        self.solver.solve();
        match self.solver.solution.status {
            SolverStatus::Solved => QpStatus::Solved,
            SolverStatus::AlmostSolved => QpStatus::AlmostSolved,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => QpStatus::Infeasible,
            SolverStatus::MaxIterations | SolverStatus::MaxTime => QpStatus::MaxIterations,
            _ => QpStatus::Failed,
        }
    }

    fn primal(&self) -> &[f64] {
        &self.solver.solution.x
    }

    fn dual(&self) -> &[f64] {
        &self.solver.solution.z
    }

    fn iterations(&self) -> u32 {
        self.solver.solution.iterations
    }

    fn tolerance(&self) -> f64 {
        self.settings.tol_feas
    }

    fn set_tolerance(&mut self, tol: f64) {
        self.settings.tol_gap_abs = tol;
        self.settings.tol_gap_rel = tol;
        self.settings.tol_feas = tol;
        // A tolerance is a setting clarabel takes between solves.
        let _ = self.solver.update_settings(self.settings.clone());
    }
}
