//! The estimator's rewrite: `mhe!` declares a measurement function and
//! inputs, and its least-squares residuals are formed from them.

use super::{Blocks, Lowerer, Seen};
use crate::ast::Problem;

impl Lowerer {
    /// The stage residual is the measured minus the predicted outputs,
    /// then the measured minus the estimated inputs; the terminal residual
    /// the outputs alone.
    pub(super) fn mhe_residuals(&mut self, problem: &Problem, seen_items: &Seen, b: &mut Blocks, nx: usize, nu: usize) {
        if !seen_items.contains_key("measurement") {
            self.errors
                .push(problem.name.span(), "`mhe!` needs `measurement { .. }`: one row per measured component, `angle` before angles");
        }
        b.stage_res = b.meas.clone();
        b.stage_angles = b.meas_angles.clone();
        for i in 0..nu {
            let v = self.g.var(nx + i);
            b.stage_res.push(v);
            b.stage_angles.push(false);
        }
        b.term_res = std::mem::take(&mut b.meas);
        b.term_angles = std::mem::take(&mut b.meas_angles);
    }
}
