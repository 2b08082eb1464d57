//! The inequality rows of the QP, fixed when the solver is created: one row
//! per finite side of every bound and constraint, and one per slack.
//! Both QP forms share this catalog; they differ in the coefficients.

use crate::model::{OcpModel, SoftPenalty};
use alloc::vec::Vec;

/// What one inequality row constrains (`upper`: the row is `expr <= hi`,
/// otherwise `-expr <= -lo`).
#[derive(Clone, Copy, Debug)]
pub enum RowKind {
    /// Control `i` of stage `k`.
    Control {
        /// Stage.
        k: usize,
        /// Component.
        i: usize,
    },
    /// State `i` of stage `k` (`1..=N`, and 0 when the initial state is free).
    State {
        /// Stage.
        k: usize,
        /// Component.
        i: usize,
    },
    /// Path constraint `i` of stage `k` (`0..N`).
    Path {
        /// Stage.
        k: usize,
        /// Constraint row.
        i: usize,
    },
    /// Terminal constraint `i`.
    Terminal {
        /// Constraint row.
        i: usize,
    },
    /// `s_j >= 0`.
    Slack {
        /// Slack index.
        j: usize,
    },
}

/// One inequality row of the QP.
#[derive(Clone, Copy, Debug)]
pub struct Row {
    /// What it constrains.
    pub kind: RowKind,
    /// `expr <= hi` (true) or `-expr <= -lo` (false).
    pub upper: bool,
    /// The slack that relaxes this row, for soft constraints.
    pub slack: Option<usize>,
    /// Its coefficients are the same at every linearization: a bound, a
    /// slack's row, or a constraint whose Jacobian the macro found
    /// constant ([`OcpModel::PATH_JAC_CONSTANT`]).
    pub constant_coefficients: bool,
}

/// One slack variable: which constraint it softens and its penalty.
#[derive(Clone, Copy, Debug)]
pub struct Slack {
    /// Its penalty.
    pub penalty: SoftPenalty,
}

impl Slack {
    /// The quadratic weight the back ends use: `l2`, at least 1e-8, so
    /// that the slack's block stays positive definite where `l2` is zero.
    pub(crate) fn quadratic_weight(&self) -> f64 {
        self.penalty.l2.max(1e-8)
    }
}

/// The catalog of a problem's inequality rows and slacks.
#[derive(Clone)]
pub struct Rows {
    /// The rows, stage by stage.
    pub rows: Vec<Row>,
    /// The slacks of the soft rows.
    pub slacks: Vec<Slack>,
    /// `stage_start[k]..stage_start[k + 1]`: the rows of stage `k`
    /// (controls, then states, then path constraints); stage `N` holds the
    /// state bounds and terminal constraints; the slack rows come last.
    pub stage_start: Vec<usize>,
    /// The rows by kind, for the right-hand sides of every preparation.
    pub(crate) by_kind: RowsByKind,
}

/// A row whose right-hand side is `hi_i - v` (`upper`) or `v - lo_i`, with
/// `v` at `offset` of its kind's column-major values (`u`, `x`, the path
/// constraints' `g` per stage, the terminal `g_N`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct RhsEntry {
    pub row: usize,
    pub offset: usize,
    pub i: usize,
    pub upper: bool,
}

/// The rows grouped by kind: each group's right-hand sides are one loop
/// without a match per row (a match and 2-D indexing per row cost more
/// than the subtraction they select).
#[derive(Clone, Default)]
pub(crate) struct RowsByKind {
    pub control: Vec<RhsEntry>,
    pub state: Vec<RhsEntry>,
    pub path: Vec<RhsEntry>,
    pub terminal: Vec<RhsEntry>,
    pub slack: Vec<usize>,
}

impl RowsByKind {
    fn new(rows: &[Row], (nx, nu, ng): (usize, usize, usize)) -> Self {
        let mut by = RowsByKind::default();
        for (row, r) in rows.iter().enumerate() {
            let upper = r.upper;
            match r.kind {
                RowKind::Control { k, i } => by.control.push(RhsEntry { row, offset: i + k * nu, i, upper }),
                RowKind::State { k, i } => by.state.push(RhsEntry { row, offset: i + k * nx, i, upper }),
                RowKind::Path { k, i } => by.path.push(RhsEntry { row, offset: i + k * ng, i, upper }),
                RowKind::Terminal { i } => by.terminal.push(RhsEntry { row, offset: i, i, upper }),
                RowKind::Slack { .. } => by.slack.push(row),
            }
        }
        by
    }
}

impl Rows {
    /// `free_x0`: the initial state is a variable (estimation), so its bounds are rows too.
    /// The rows of `M` over `n` stages.
    pub fn new<M: OcpModel>(n: usize, free_x0: bool) -> Self {
        let mut rows = Vec::new();
        let mut slacks = Vec::new();
        let mut stage_start = Vec::new();
        let constant = |flags: &[bool], i: usize| flags.get(i).copied().unwrap_or(false);
        let both_sides = |rows: &mut Vec<Row>, kind: RowKind, lo: f64, hi: f64, slack: Option<usize>| {
            let constant_coefficients = match kind {
                RowKind::Path { i, .. } => constant(M::PATH_JAC_CONSTANT, i),
                RowKind::Terminal { i } => constant(M::TERMINAL_CONSTRAINT_JAC_CONSTANT, i),
                RowKind::Control { .. } | RowKind::State { .. } | RowKind::Slack { .. } => true,
            };
            if lo.is_finite() {
                rows.push(Row { kind, upper: false, slack, constant_coefficients });
            }
            if hi.is_finite() {
                rows.push(Row { kind, upper: true, slack, constant_coefficients });
            }
        };
        for k in 0..=n {
            stage_start.push(rows.len());
            if k < n {
                for i in 0..M::NU {
                    both_sides(&mut rows, RowKind::Control { k, i }, M::CONTROL_LOWER[i], M::CONTROL_UPPER[i], None);
                }
            }
            if k > 0 || free_x0 {
                for i in 0..M::NX {
                    both_sides(&mut rows, RowKind::State { k, i }, M::STATE_LOWER[i], M::STATE_UPPER[i], None);
                }
            }
            if k < n {
                for i in 0..M::NG {
                    // At stage 0 a state-only row is fixed by the initial state.
                    if k == 0 && !M::PATH_USES_CONTROL[i] {
                        continue;
                    }
                    let slack = M::PATH_SOFT[i].map(|penalty| {
                        slacks.push(Slack { penalty });
                        slacks.len() - 1
                    });
                    both_sides(&mut rows, RowKind::Path { k, i }, M::PATH_LOWER[i], M::PATH_UPPER[i], slack);
                }
            } else {
                for i in 0..M::NGN {
                    let slack = M::TERMINAL_SOFT[i].map(|penalty| {
                        slacks.push(Slack { penalty });
                        slacks.len() - 1
                    });
                    both_sides(&mut rows, RowKind::Terminal { i }, M::TERMINAL_LOWER[i], M::TERMINAL_UPPER[i], slack);
                }
            }
        }
        stage_start.push(rows.len());
        for j in 0..slacks.len() {
            rows.push(Row { kind: RowKind::Slack { j }, upper: true, slack: Some(j), constant_coefficients: true });
        }
        let by_kind = RowsByKind::new(&rows, (M::NX, M::NU, M::NG));
        Rows { rows, slacks, stage_start, by_kind }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Per row, the entries of `(x_k, u_k)` (indices `0..NX`, then `NX..NX+NU`)
    /// on which it can depend, from the model's compile-time sparsity.
    pub fn nonzeros<M: OcpModel>(&self) -> Vec<Vec<usize>> {
        let (nx, ng, ngn) = (M::NX, M::NG, M::NGN);
        let cols = |pattern: &[usize], rows: usize, i: usize, offset: usize| {
            pattern.iter().filter(|&&e| e % rows == i).map(|&e| offset + e / rows).collect::<Vec<_>>()
        };
        self.rows
            .iter()
            .map(|row| match row.kind {
                RowKind::Control { i, .. } => vec![nx + i],
                RowKind::State { i, .. } => vec![i],
                RowKind::Path { i, .. } => {
                    let mut v = cols(M::PATH_JAC_X_NZ, ng, i, 0);
                    v.extend(cols(M::PATH_JAC_U_NZ, ng, i, nx));
                    v
                }
                RowKind::Terminal { i } => cols(M::TERMINAL_CONSTRAINT_JAC_X_NZ, ngn, i, 0),
                RowKind::Slack { .. } => vec![],
            })
            .collect()
    }
}
