//! The rows of the blocks: `let` and `for` handled, each residual,
//! constraint and bound row checked and lowered.

use super::symbols::is_reserved;
use super::{Constraint, Ctx, Lowerer, MAX_UNROLLED};
use crate::ast::*;
use crate::sym::{Graph, Id};
use proc_macro2::Span;
use std::collections::HashMap;
use syn::spanned::Spanned;

impl Lowerer {
    /// Runs `row` on every row statement of `body`, handling `let` and `for`.
    pub(super) fn rows(&mut self, body: &[Stmt], ctx: Ctx, row: &mut dyn FnMut(&mut Self, &Stmt)) {
        self.scopes.push(HashMap::new());
        for stmt in body {
            match stmt {
                Stmt::Let { name, value } => {
                    let s = name.to_string();
                    if self.consts.contains_key(&s)
                        || self.const_arrays.contains_key(&s)
                        || self.symbols.contains_key(&s)
                        || is_reserved(&s)
                    {
                        self.errors.push(name.span(), format!("`let {s}` shadows a declared name; choose another name"));
                        continue;
                    }
                    if let Some(id) = self.expr(value, ctx) {
                        self.scopes.last_mut().unwrap().insert(s, id);
                    }
                }
                Stmt::For { var, start, end, inclusive, body, .. } => {
                    let a = self.int_value(start, "a loop range");
                    let b = self.int_value(end, "a loop range");
                    let (Some(a), Some(b)) = (a, b) else { continue };
                    let b = if *inclusive { b + 1 } else { b };
                    if b - a > MAX_UNROLLED as i64 {
                        self.errors.push(start.span(), format!("a loop of more than {MAX_UNROLLED} iterations is not unrolled"));
                        continue;
                    }
                    for i in a..b {
                        // Nested loops multiply: the budget is the whole declaration's.
                        self.unrolled += 1;
                        if self.unrolled > MAX_UNROLLED {
                            if self.unrolled == MAX_UNROLLED + 1 {
                                self.errors
                                    .push(start.span(), format!("the declaration unrolls more than {MAX_UNROLLED} loop iterations in all"));
                            }
                            break;
                        }
                        let c = self.g.constant(i as f64);
                        self.scopes.push(HashMap::from([(var.to_string(), c)]));
                        self.rows(body, ctx, row);
                        self.scopes.pop();
                    }
                }
                _ => row(self, stmt),
            }
        }
        self.scopes.pop();
    }

    /// `huber`: the thresholds of the measurement rows (`None` where
    /// `huber(k)` is not allowed).
    pub(super) fn residual_row(&mut self, stmt: &Stmt, ctx: Ctx, out: &mut Vec<Id>, angles: &mut Vec<bool>, huber: Option<&mut Vec<f64>>) {
        match stmt {
            Stmt::Row { row, soft: None, angle, huber: h, .. } if row.parts.len() == 1 => {
                let threshold = match (h, &huber) {
                    (None, _) => Some(f64::INFINITY),
                    (Some(h), Some(_)) => match self.const_value(&h.threshold, "a Huber threshold") {
                        Some(k) if k > 0.0 => Some(k),
                        Some(k) => {
                            self.errors.push(h.threshold.span(), format!("a Huber threshold must be positive, this is {k}"));
                            None
                        }
                        None => None,
                    },
                    (Some(h), None) => {
                        self.errors.push(h.keyword.span(), "`huber(k)` marks `mhe!` measurement rows, where the estimator reweights them");
                        None
                    }
                };
                if let Some(id) = self.expr(&row.parts[0], ctx) {
                    out.push(id);
                    angles.push(angle.is_some());
                    if let Some(hs) = huber {
                        hs.push(threshold.unwrap_or(f64::INFINITY));
                    }
                }
            }
            Stmt::Row { soft: Some(s), .. } => {
                self.errors.push(s.keyword.span(), "`soft` belongs to constraints; a residual row is an expression `r;`")
            }
            Stmt::Row { span, .. } => self.errors.push(
                *span,
                "a residual row is an expression `r;` (its square, weighted, enters the cost); comparisons belong in `path_constraints`",
            ),
            Stmt::Equation { op, .. } => {
                self.errors.push(op.span(), format!("`{op}(..) = ..` belongs in `dynamics`; a residual row is an expression `r;`"))
            }
            _ => {}
        }
    }

    /// A row of `stage_cost` or `terminal_cost`: an expression, one term of
    /// the sum that is the cost.
    pub(super) fn cost_row(&mut self, stmt: &Stmt, ctx: Ctx, out: &mut Vec<Id>) {
        match stmt {
            Stmt::Row { row, soft: None, angle: None, huber: None, .. } if row.parts.len() == 1 => {
                if let Some(id) = self.expr(&row.parts[0], ctx) {
                    out.push(id);
                }
            }
            Stmt::Row { angle: Some(a), .. } => self
                .errors
                .push(a.span(), "`angle` marks a residual row, whose difference to its reference is wrapped; a cost row is a term `c;`"),
            Stmt::Row { huber: Some(h), .. } => {
                self.errors.push(h.keyword.span(), "`huber(k)` marks `mhe!` measurement rows; a cost row is a term `c;`")
            }
            Stmt::Row { soft: Some(s), .. } => {
                self.errors.push(s.keyword.span(), "`soft` belongs to constraints; a cost row is a term `c;`")
            }
            Stmt::Row { span, .. } => self.errors.push(
                *span,
                "a cost row is an expression `c;` (the rows are summed into the cost); comparisons belong in `path_constraints`",
            ),
            Stmt::Equation { op, .. } => {
                self.errors.push(op.span(), format!("`{op}(..) = ..` belongs in `dynamics`; a cost row is an expression `c;`"))
            }
            _ => {}
        }
    }

    pub(super) fn constraint_row(&mut self, stmt: &Stmt, ctx: Ctx, out: &mut Vec<Constraint>) {
        let (row, soft, span) = match stmt {
            Stmt::Row { angle: Some(a), .. } => {
                self.errors.push(a.span(), "`angle` marks residual and measurement rows, not constraints");
                return;
            }
            Stmt::Row { huber: Some(h), .. } => {
                self.errors.push(h.keyword.span(), "`huber(k)` marks `mhe!` measurement rows, not constraints");
                return;
            }
            Stmt::Row { row, soft, span, .. } => (row, soft, *span),
            Stmt::Equation { op, .. } => {
                self.errors.push(op.span(), format!("`{op}(..) = ..` belongs in `dynamics`; a constraint is `lo <= g <= hi;`"));
                return;
            }
            _ => return,
        };
        let soft = match soft {
            None => None,
            Some(s) => {
                let l1 = s.l1.as_ref().map_or(Some(0.0), |e| self.nonneg_value(e, "an L1 penalty"));
                let l2 = s.l2.as_ref().map_or(Some(0.0), |e| self.nonneg_value(e, "a quadratic penalty"));
                match (l1, l2) {
                    (Some(a), Some(b)) => Some((a, b)),
                    _ => return,
                }
            }
        };
        let parts: Vec<Option<Id>> = row.parts.iter().map(|p| self.expr(p, ctx)).collect();
        if parts.iter().any(|p| p.is_none()) {
            return;
        }
        let parts: Vec<Id> = parts.into_iter().map(|p| p.unwrap()).collect();
        let consts: Vec<Option<f64>> = parts.iter().map(|&p| self.g.as_const(p)).collect();
        let (g, lo, hi) = match (parts.len(), row.ops.as_slice()) {
            (1, _) => {
                self.errors.push(span, "a constraint needs a comparison: `g <= hi;`, `lo <= g;` or `lo <= g <= hi;`");
                return;
            }
            (2, [op]) => {
                // One side constant: a bound on the other; else `a - b` against 0.
                let (a, b) = (parts[0], parts[1]);
                let (g, c, g_on_left) = match (consts[0], consts[1]) {
                    (_, Some(c)) => (a, c, true),
                    (Some(c), None) => (b, c, false),
                    (None, None) => (self.g.sub(a, b), 0.0, true),
                };
                match (op, g_on_left) {
                    (RowOp::Eq, _) => (g, c, c),
                    (RowOp::Le, true) | (RowOp::Ge, false) => (g, f64::NEG_INFINITY, c),
                    (RowOp::Ge, true) | (RowOp::Le, false) => (g, c, f64::INFINITY),
                }
            }
            (3, [op1, op2]) if op1 == op2 && *op1 != RowOp::Eq => {
                let (Some(a), Some(c)) = (consts[0], consts[2]) else {
                    self.errors.push(span, "in `lo <= g <= hi` both ends must be compile-time constants");
                    return;
                };
                let (lo, hi) = if *op1 == RowOp::Le { (a, c) } else { (c, a) };
                if lo > hi {
                    self.errors.push(span, format!("empty constraint: lower end {lo} is above upper end {hi}"));
                    return;
                }
                (parts[1], lo, hi)
            }
            _ => {
                self.errors.push(span, "expected `g <= hi`, `lo <= g`, `g == c` or `lo <= g <= hi` (both `<=` or both `>=`)");
                return;
            }
        };
        if self.g.as_const(g).is_some() {
            self.errors.push(span, "this constraint does not depend on any state or control");
            return;
        }
        if soft.is_some() && lo == hi {
            self.errors.push(span, "an equality constraint cannot be soft");
            return;
        }
        out.push(Constraint { g, lo, hi, soft });
    }

    /// `path_constraints(with_terminal)`: copies the rows to stage `N`,
    /// which has no control, so a row that uses one is an error.
    pub(super) fn extend_to_terminal(&mut self, span: Span, path: &[Constraint], terminal: &mut Vec<Constraint>) {
        let (nx, nu) = (self.declared.nx(), self.declared.nu());
        let controls: Vec<usize> = (nx..nx + nu).collect();
        for (i, c) in path.iter().enumerate() {
            let uses_control = self.g.jacobian_forward(&[c.g], &controls)[0].iter().any(|&d| d != Graph::ZERO);
            if uses_control {
                self.errors.push(
                    span,
                    format!("path constraint {i} uses a control, so `with_terminal` cannot apply it at the terminal stage, which has no control"),
                );
                continue;
            }
            terminal.push(Constraint { g: c.g, lo: c.lo, hi: c.hi, soft: c.soft });
        }
    }

    pub(super) fn bound_row(&mut self, stmt: &Stmt, xb: &mut [Option<(f64, f64)>], ub: &mut [Option<(f64, f64)>]) {
        let (row, span) = match stmt {
            Stmt::Row { huber: Some(h), .. } => {
                self.errors.push(h.keyword.span(), "`huber(k)` marks `mhe!` measurement rows, not bounds");
                return;
            }
            Stmt::Row { angle: Some(a), .. } => {
                self.errors.push(a.span(), "`angle` marks residual and measurement rows, not bounds");
                return;
            }
            Stmt::Row { row, soft: None, span, .. } => (row, *span),
            Stmt::Row { soft: Some(s), .. } => {
                self.errors.push(s.keyword.span(), "simple bounds are hard; use `path_constraints` for a soft constraint");
                return;
            }
            _ => {
                self.errors.push(self_span(stmt), "a bound is `lo <= name <= hi;` on a state or control");
                return;
            }
        };
        // Find the part that names a symbol.
        let sym_pos: Vec<usize> = (0..row.parts.len()).filter(|&i| !self.is_constant_syntax(&row.parts[i])).collect();
        if sym_pos.len() != 1 || row.parts.len() < 2 {
            self.errors.push(span, "a bound is `lo <= name <= hi;`, `name <= hi;` or `name >= lo;` on one state or control");
            return;
        }
        let k = sym_pos[0];
        let Some((kind, index)) = self.symbol_ref(&row.parts[k]) else { return };
        let (lo, hi) = {
            let vals: Vec<Option<f64>> =
                row.parts.iter().enumerate().map(|(i, p)| if i == k { Some(0.0) } else { self.const_value(p, "a bound") }).collect();
            if vals.iter().any(|v| v.is_none()) {
                return;
            }
            let v: Vec<f64> = vals.into_iter().map(|v| v.unwrap()).collect();
            match (row.parts.len(), k, row.ops.as_slice()) {
                (2, 0, [RowOp::Le]) => (f64::NEG_INFINITY, v[1]),
                (2, 0, [RowOp::Ge]) => (v[1], f64::INFINITY),
                (2, 1, [RowOp::Le]) => (v[0], f64::INFINITY),
                (2, 1, [RowOp::Ge]) => (f64::NEG_INFINITY, v[0]),
                (_, _, [RowOp::Eq]) => (v[1 - k], v[1 - k]),
                (3, 1, [RowOp::Le, RowOp::Le]) => (v[0], v[2]),
                (3, 1, [RowOp::Ge, RowOp::Ge]) => (v[2], v[0]),
                _ => {
                    self.errors.push(span, "a bound is `lo <= name <= hi;` (both `<=` or both `>=`)");
                    return;
                }
            }
        };
        if lo > hi {
            self.errors.push(span, format!("empty bound: lower end {lo} is above upper end {hi}"));
            return;
        }
        let slot = match kind {
            SymbolKind::State => &mut xb[index],
            SymbolKind::Control => &mut ub[index],
            SymbolKind::Param => {
                self.errors.push(row.parts[k].span(), "bounds apply to states and controls; a parameter is given at run time");
                return;
            }
        };
        if slot.is_some() {
            self.errors.push(row.parts[k].span(), "this component is bounded twice; give one bound `lo <= name <= hi;`");
            return;
        }
        *slot = Some((lo, hi));
    }
}

fn self_span(stmt: &Stmt) -> Span {
    match stmt {
        Stmt::Let { name, .. } => name.span(),
        Stmt::For { span, .. } => *span,
        Stmt::Equation { op, .. } => op.span(),
        Stmt::Row { span, .. } => *span,
    }
}
