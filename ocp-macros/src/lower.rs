//! The syntax tree into a [`Model`]: names resolved, loops unrolled, every
//! check made (with all errors collected), the ODE discretized through its
//! integrator, and the Jacobians each solver function needs derived.

use crate::ast::*;
use crate::sym::{Cmp, Graph, Id, Op1};
use proc_macro2::Span;
use std::collections::HashMap;
use syn::spanned::Spanned;
use syn::{Expr, Ident, Lit};

/// Collects every error of a declaration, to report them all at once.
#[derive(Default)]
pub struct Errors(Vec<syn::Error>);

impl Errors {
    pub fn push(&mut self, span: Span, msg: impl std::fmt::Display) {
        self.0.push(syn::Error::new(span, msg));
    }
    pub fn into_result(self) -> Result<(), syn::Error> {
        let mut it = self.0.into_iter();
        match it.next() {
            None => Ok(()),
            Some(mut first) => {
                for e in it {
                    first.combine(e);
                }
                Err(first)
            }
        }
    }
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

/// A constraint row `lo <= g <= hi`.
pub struct Constraint {
    pub g: Id,
    pub lo: f64,
    pub hi: f64,
    pub soft: Option<(f64, f64)>,
}

/// A function of the model with its outputs and, when asked for, Jacobians
/// (row-major `rows x cols` nodes).
pub struct Function {
    pub values: Vec<Id>,
    pub jac_x: Vec<Vec<Id>>,
    pub jac_u: Vec<Vec<Id>>,
}

/// Everything the emitter needs.
pub struct Model {
    pub graph: Graph,
    pub horizon: usize,
    pub dt: Option<f64>,
    pub state_names: Vec<String>,
    pub control_names: Vec<String>,
    pub param_names: Vec<String>,
    pub ode: Option<Vec<Id>>,
    pub dynamics: Function,
    pub stage_residual: Function,
    pub terminal_residual: Function,
    pub path: Vec<Constraint>,
    pub path_fn: Function,
    pub terminal: Vec<Constraint>,
    pub terminal_fn: Function,
    pub x_bounds: Vec<(f64, f64)>,
    pub u_bounds: Vec<(f64, f64)>,
    /// Residual rows declared `angle`.
    pub stage_angles: Vec<bool>,
    pub terminal_angles: Vec<bool>,
    /// Rows of the measurement function (`mhe!`), 0 for `ocp!`.
    pub nmeas: usize,
    /// Huber threshold of each measurement row (infinite: plain least squares).
    pub measurement_huber: Vec<f64>,
}

impl Model {
    pub fn nx(&self) -> usize {
        self.state_names.len()
    }
    pub fn nu(&self) -> usize {
        self.control_names.len()
    }
    pub fn np(&self) -> usize {
        self.param_names.len()
    }
}

#[derive(Clone)]
struct Symbol {
    kind: SymbolKind,
    /// Index of the first element in its own vector (states, controls or params).
    offset: usize,
    /// `Some(n)` for a family `x[n]`.
    len: Option<usize>,
    span: Span,
}

/// Where an expression stands, which decides what it may use.
#[derive(Clone, Copy, PartialEq)]
enum Ctx {
    /// Compile-time constant: no states, controls or parameters.
    Const(&'static str),
    /// A stage function of states, controls and parameters.
    Stage(&'static str),
    /// A terminal function: no controls.
    Terminal(&'static str),
}

const FUNCTIONS_1: &[(&str, Op1)] = &[
    ("sin", Op1::Sin),
    ("cos", Op1::Cos),
    ("tan", Op1::Tan),
    ("asin", Op1::Asin),
    ("acos", Op1::Acos),
    ("atan", Op1::Atan),
    ("sinh", Op1::Sinh),
    ("cosh", Op1::Cosh),
    ("tanh", Op1::Tanh),
    ("exp", Op1::Exp),
    ("ln", Op1::Ln),
    ("sqrt", Op1::Sqrt),
    ("abs", Op1::Abs),
];
const FUNCTIONS_OTHER: &[(&str, usize)] = &[("atan2", 2), ("pow", 2), ("powi", 2), ("powf", 2), ("sq", 1), ("sabs", 2)];
const NOT_DIFFERENTIABLE: &[&str] = &["floor", "ceil", "round", "trunc", "fract", "sign", "signum", "min", "max", "clamp"];
const SUPPORTED: &str = "sin, cos, tan, asin, acos, atan, atan2, sinh, cosh, tanh, exp, ln, sqrt, abs, \
sabs (smooth abs: sabs(x, eps) = sqrt(x^2 + eps)), sq, pow, powi";

struct Lowerer {
    g: Graph,
    errors: Errors,
    consts: HashMap<String, (Id, Span)>,
    symbols: HashMap<String, Symbol>,
    /// `let` bindings and loop variables, innermost last.
    scopes: Vec<HashMap<String, Id>>,
    counts: [usize; 3],
    names: [Vec<String>; 3],
}

pub fn lower(problem: &Problem) -> Result<Model, syn::Error> {
    let mut l = Lowerer {
        g: Graph::new(),
        errors: Errors::default(),
        consts: HashMap::new(),
        symbols: HashMap::new(),
        scopes: Vec::new(),
        counts: [0; 3],
        names: Default::default(),
    };
    let model = l.run(problem);
    l.errors.into_result()?;
    Ok(model.expect("a model without errors"))
}

impl Lowerer {
    fn run(&mut self, problem: &Problem) -> Option<Model> {
        // Pass 1: declarations (constants in order, then symbols), so that
        // blocks may use any symbol whatever the order of items.
        let mut horizon = None;
        let mut seen_items: HashMap<&'static str, Span> = HashMap::new();
        for item in &problem.items {
            match item {
                Item::Const(decls) => {
                    for d in decls {
                        let v = self.const_value(&d.value, "a constant");
                        if let Some(v) = v {
                            if self.check_fresh(&d.name) {
                                let id = self.g.constant(v);
                                self.consts.insert(d.name.to_string(), (id, d.name.span()));
                            }
                        }
                    }
                }
                Item::Symbols { kind, decls, .. } => {
                    for d in decls {
                        let len = match &d.len {
                            None => None,
                            Some(e) => match self.int_value(e, "a family's length") {
                                Some(n) if n > 0 => Some(n as usize),
                                Some(n) => {
                                    self.errors.push(e.span(), format!("a family needs a positive length, found {n}"));
                                    None
                                }
                                None => None,
                            },
                        };
                        if self.check_fresh(&d.name) {
                            let k = *kind as usize;
                            let offset = self.counts[k];
                            let n = len.unwrap_or(1);
                            self.counts[k] += n;
                            for i in 0..n {
                                self.names[k].push(match len {
                                    Some(_) => format!("{}[{i}]", d.name),
                                    None => d.name.to_string(),
                                });
                            }
                            self.symbols
                                .insert(d.name.to_string(), Symbol { kind: *kind, offset, len, span: d.name.span() });
                        }
                    }
                }
                Item::Horizon { keyword, value } => {
                    if let Some(prev) = seen_items.insert("horizon", keyword.span()) {
                        self.duplicate_item(keyword, prev);
                    }
                    horizon = self.horizon(value);
                }
                _ => {}
            }
        }
        let (nx, nu) = (self.counts[0], self.counts[1]);
        if nx == 0 {
            self.errors.push(problem.name.span(), "the problem declares no state: add `state x, y;`");
        }

        // Pass 2: the blocks.
        let mut dynamics: Option<(Vec<Id>, Option<Vec<Id>>)> = None;
        let mut dt = None;
        let mut stage_res = Vec::new();
        let mut term_res = Vec::new();
        let mut stage_angles = Vec::new();
        let mut term_angles = Vec::new();
        let mut meas = Vec::new();
        let mut meas_angles = Vec::new();
        let mut meas_huber = Vec::new();
        let mut path = Vec::new();
        let mut terminal = Vec::new();
        let mut x_bounds: Vec<Option<(f64, f64)>> = vec![None; nx];
        let mut u_bounds: Vec<Option<(f64, f64)>> = vec![None; nu];
        let mut path_with_terminal = None;
        for item in &problem.items {
            match item {
                Item::Dynamics(d) => {
                    if let Some(prev) = seen_items.insert("dynamics", d.keyword.span()) {
                        self.duplicate_item(&d.keyword, prev);
                        continue;
                    }
                    dt = d.dt.as_ref().and_then(|e| self.positive_value(e, "the sample time `dt`"));
                    dynamics = self.dynamics(d, dt);
                }
                Item::Block { kind, keyword, options, body } => {
                    if let Some(prev) = seen_items.insert(kind.keyword(), keyword.span()) {
                        self.duplicate_item(keyword, prev);
                        continue;
                    }
                    for opt in options {
                        if *kind == BlockKind::PathConstraints && opt == "with_terminal" {
                            path_with_terminal = Some(opt.span());
                        } else {
                            self.errors.push(
                                opt.span(),
                                format!(
                                    "unknown option `{opt}` of `{}`{}",
                                    kind.keyword(),
                                    if *kind == BlockKind::PathConstraints { "; expected `with_terminal`" } else { "; it takes none" }
                                ),
                            );
                        }
                    }
                    match kind {
                        BlockKind::StageResidual => self.rows(body, Ctx::Stage("stage_residual"), &mut |l, stmt| {
                            l.residual_row(stmt, Ctx::Stage("stage_residual"), &mut stage_res, &mut stage_angles, None)
                        }),
                        BlockKind::TerminalResidual => self.rows(body, Ctx::Terminal("terminal_residual"), &mut |l, stmt| {
                            l.residual_row(stmt, Ctx::Terminal("terminal_residual"), &mut term_res, &mut term_angles, None)
                        }),
                        BlockKind::Measurement => self.rows(body, Ctx::Terminal("measurement"), &mut |l, stmt| {
                            l.residual_row(stmt, Ctx::Terminal("measurement"), &mut meas, &mut meas_angles, Some(&mut meas_huber))
                        }),
                        BlockKind::PathConstraints => self.rows(body, Ctx::Stage("path_constraints"), &mut |l, stmt| {
                            l.constraint_row(stmt, Ctx::Stage("path_constraints"), &mut path)
                        }),
                        BlockKind::TerminalConstraints => {
                            self.rows(body, Ctx::Terminal("terminal_constraints"), &mut |l, stmt| {
                                l.constraint_row(stmt, Ctx::Terminal("terminal_constraints"), &mut terminal)
                            })
                        }
                        BlockKind::Bounds => self.rows(body, Ctx::Const("bounds"), &mut |l, stmt| {
                            l.bound_row(stmt, &mut x_bounds, &mut u_bounds)
                        }),
                    }
                }
                _ => {}
            }
        }
        if let Some(span) = path_with_terminal {
            self.extend_to_terminal(span, &path, &mut terminal);
        }
        let nmeas = meas.len();
        if problem.kind == Kind::Mhe {
            if !seen_items.contains_key("measurement") {
                self.errors.push(problem.name.span(), "`mhe!` needs `measurement { .. }`: one row per measured component, `angle` before angles");
            }
            // Residuals: measured minus predicted outputs, then measured minus estimated inputs.
            stage_res = meas.clone();
            stage_angles = meas_angles.clone();
            for i in 0..nu {
                let v = self.g.var(nx + i);
                stage_res.push(v);
                stage_angles.push(false);
            }
            term_res = meas;
            term_angles = meas_angles;
        }
        if !seen_items.contains_key("dynamics") {
            self.errors.push(
                problem.name.span(),
                "the problem has no `dynamics`: add `dynamics ode(rk4, dt = ..) { der(x) = ..; }` or `dynamics discrete { next(x) = ..; }`",
            );
        }
        let declares_objective = seen_items.contains_key("stage_residual")
            || seen_items.contains_key("terminal_residual")
            || problem.kind == Kind::Mhe;
        if !declares_objective || (self.errors.is_empty() && stage_res.is_empty() && term_res.is_empty()) {
            self.errors.push(
                problem.name.span(),
                "the problem has no objective: add `stage_residual { .. }` and/or `terminal_residual { .. }` (least-squares rows)",
            );
        }
        if !self.errors.is_empty() {
            return None;
        }
        let (next, ode) = dynamics?;
        let horizon = horizon.unwrap_or_else(|| {
            self.errors.push(problem.name.span(), "the problem has no horizon: add `horizon = 20;`");
            0
        });
        if !self.errors.is_empty() {
            return None;
        }

        let xu: Vec<usize> = (0..nx + nu).collect();
        let xs: Vec<usize> = (0..nx).collect();
        let dyn_fn = self.function(next, &xu, nx);
        let stage_fn = self.function(stage_res, &xu, nx);
        let term_fn = self.function(term_res, &xs, nx);
        let path_fn = self.function(path.iter().map(|c: &Constraint| c.g).collect(), &xu, nx);
        let terminal_fn = self.function(terminal.iter().map(|c: &Constraint| c.g).collect(), &xs, nx);
        let unbounded = (f64::NEG_INFINITY, f64::INFINITY);
        Some(Model {
            graph: std::mem::take(&mut self.g),
            horizon,
            dt,
            state_names: std::mem::take(&mut self.names[0]),
            control_names: std::mem::take(&mut self.names[1]),
            param_names: std::mem::take(&mut self.names[2]),
            ode,
            dynamics: dyn_fn,
            stage_residual: stage_fn,
            terminal_residual: term_fn,
            path,
            path_fn,
            terminal,
            terminal_fn,
            x_bounds: x_bounds.into_iter().map(|b| b.unwrap_or(unbounded)).collect(),
            u_bounds: u_bounds.into_iter().map(|b| b.unwrap_or(unbounded)).collect(),
            stage_angles,
            terminal_angles: term_angles,
            nmeas,
            measurement_huber: meas_huber,
        })
    }

    /// Values and Jacobians, split into the state and control columns.
    fn function(&mut self, values: Vec<Id>, vars: &[usize], nx: usize) -> Function {
        let jac = self.g.jacobian(&values, vars, &values);
        let jac_x = jac.iter().map(|row| row[..nx].to_vec()).collect();
        let jac_u = jac.iter().map(|row| row[nx..].to_vec()).collect();
        Function { values, jac_x, jac_u }
    }

    fn duplicate_item(&mut self, keyword: &Ident, _prev: Span) {
        self.errors.push(keyword.span(), format!("`{keyword}` is given twice; give it once"));
    }

    /// Checks that a new global name is not taken; reports and returns false if it is.
    fn check_fresh(&mut self, name: &Ident) -> bool {
        let s = name.to_string();
        let prev = self.consts.get(&s).map(|c| ("constant", c.1)).or_else(|| {
            self.symbols.get(&s).map(|sym| (sym.kind.noun(), sym.span))
        });
        if let Some((what, _)) = prev {
            self.errors.push(name.span(), format!("`{s}` is declared twice: it is already {}", article(what)));
            return false;
        }
        if is_reserved(&s) {
            self.errors.push(name.span(), format!("`{s}` is the name of a built-in function; choose another name"));
            return false;
        }
        true
    }

    fn horizon(&mut self, value: &Expr) -> Option<usize> {
        // A literal passed through `macro_rules!` arrives wrapped in an invisible group.
        let mut inner = value;
        while let Expr::Group(g) = inner {
            inner = &g.expr;
        }
        let is_int_lit = matches!(inner, Expr::Lit(l) if matches!(l.lit, Lit::Int(_)));
        let v = if is_int_lit { self.int_value(value, "the horizon") } else { None };
        match v {
            Some(n) if n > 0 => Some(n as usize),
            _ => {
                self.errors.push(
                    value.span(),
                    "the horizon must be a positive integer literal, the number of intervals: `horizon = 20;`",
                );
                None
            }
        }
    }

    fn const_value(&mut self, e: &Expr, what: &'static str) -> Option<f64> {
        let id = self.expr(e, Ctx::Const(what))?;
        match self.g.as_const(id) {
            Some(v) if v.is_finite() => Some(v),
            Some(v) => {
                self.errors.push(e.span(), format!("{what} must be finite, this is {v}"));
                None
            }
            None => {
                self.errors.push(e.span(), format!("{what} must be a compile-time constant"));
                None
            }
        }
    }

    fn positive_value(&mut self, e: &Expr, what: &'static str) -> Option<f64> {
        let v = self.const_value(e, what)?;
        if v > 0.0 {
            Some(v)
        } else {
            self.errors.push(e.span(), format!("{what} must be positive, found {v}"));
            None
        }
    }

    /// A compile-time integer: literals, constants, loop variables and
    /// arithmetic on them.
    fn int_value(&mut self, e: &Expr, what: &'static str) -> Option<i64> {
        let id = self.expr(e, Ctx::Const(what))?;
        match self.g.as_const(id) {
            Some(v) if v.fract() == 0.0 && v.abs() < 1e15 => Some(v as i64),
            Some(v) => {
                self.errors.push(e.span(), format!("{what} must be an integer, found {v}"));
                None
            }
            None => None,
        }
    }

    fn lookup_local(&self, name: &str) -> Option<Id> {
        self.scopes.iter().rev().find_map(|s| s.get(name).copied())
    }

    /// Runs `row` on every row statement of `body`, handling `let` and `for`.
    fn rows(&mut self, body: &[Stmt], ctx: Ctx, row: &mut dyn FnMut(&mut Self, &Stmt)) {
        self.scopes.push(HashMap::new());
        for stmt in body {
            match stmt {
                Stmt::Let { name, value } => {
                    let s = name.to_string();
                    if self.consts.contains_key(&s) || self.symbols.contains_key(&s) || is_reserved(&s) {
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
                    if b - a > 100_000 {
                        self.errors.push(start.span(), "a loop of more than 100000 iterations is not unrolled");
                        continue;
                    }
                    for i in a..b {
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
    fn residual_row(&mut self, stmt: &Stmt, ctx: Ctx, out: &mut Vec<Id>, angles: &mut Vec<bool>, huber: Option<&mut Vec<f64>>) {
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

    fn constraint_row(&mut self, stmt: &Stmt, ctx: Ctx, out: &mut Vec<Constraint>) {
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
    fn extend_to_terminal(&mut self, span: Span, path: &[Constraint], terminal: &mut Vec<Constraint>) {
        let (nx, nu) = (self.counts[0], self.counts[1]);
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

    fn nonneg_value(&mut self, e: &Expr, what: &'static str) -> Option<f64> {
        let v = self.const_value(e, what)?;
        if v >= 0.0 {
            Some(v)
        } else {
            self.errors.push(e.span(), format!("{what} must not be negative, found {v}"));
            None
        }
    }

    fn bound_row(&mut self, stmt: &Stmt, xb: &mut [Option<(f64, f64)>], ub: &mut [Option<(f64, f64)>]) {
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
            let vals: Vec<Option<f64>> = row
                .parts
                .iter()
                .enumerate()
                .map(|(i, p)| if i == k { Some(0.0) } else { self.const_value(p, "a bound") })
                .collect();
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
                self.errors.push(
                    row.parts[k].span(),
                    "bounds apply to states and controls; a parameter is given at run time",
                );
                return;
            }
        };
        if slot.is_some() {
            self.errors.push(row.parts[k].span(), "this component is bounded twice; give one bound `lo <= name <= hi;`");
            return;
        }
        *slot = Some((lo, hi));
    }

    /// True for expressions with no reference to a state, control or parameter.
    fn is_constant_syntax(&self, e: &Expr) -> bool {
        match e {
            Expr::Lit(_) => true,
            Expr::Path(p) => p.path.get_ident().map_or(false, |i| {
                let s = i.to_string();
                self.consts.contains_key(&s) || self.lookup_local(&s).is_some() || s == "PI" || s == "pi"
            }),
            Expr::Index(_) => false,
            Expr::Unary(u) => self.is_constant_syntax(&u.expr),
            Expr::Binary(b) => self.is_constant_syntax(&b.left) && self.is_constant_syntax(&b.right),
            Expr::Paren(p) => self.is_constant_syntax(&p.expr),
            Expr::Call(c) => c.args.iter().all(|a| self.is_constant_syntax(a)),
            Expr::MethodCall(m) => self.is_constant_syntax(&m.receiver) && m.args.iter().all(|a| self.is_constant_syntax(a)),
            _ => false,
        }
    }

    /// `x` or `x[i]` naming one declared scalar: its kind and index in its vector.
    fn symbol_ref(&mut self, e: &Expr) -> Option<(SymbolKind, usize)> {
        let (ident, index) = match e {
            Expr::Path(p) => (p.path.get_ident()?, None),
            Expr::Index(ix) => match &*ix.expr {
                Expr::Path(p) => (p.path.get_ident()?, Some(&*ix.index)),
                _ => {
                    self.errors.push(e.span(), "expected a state or control `x` or `x[i]`");
                    return None;
                }
            },
            _ => {
                self.errors.push(e.span(), "expected a state or control `x` or `x[i]`");
                return None;
            }
        };
        let name = ident.to_string();
        let Some(sym) = self.symbols.get(&name).cloned() else {
            self.unknown_name(ident, "a state or control");
            return None;
        };
        let i = self.element(ident, &sym, index)?;
        Some((sym.kind, sym.offset + i))
    }

    /// The element index within a symbol, checking family/scalar use.
    fn element(&mut self, ident: &Ident, sym: &Symbol, index: Option<&Expr>) -> Option<usize> {
        match (sym.len, index) {
            (None, None) => Some(0),
            (None, Some(ix)) => {
                self.errors.push(ix.span(), format!("`{ident}` is a scalar {}, not a family; remove the index", sym.kind.noun()));
                None
            }
            (Some(n), None) => {
                self.errors.push(ident.span(), format!("`{ident}` is a family of {n} {}s; index it: `{ident}[i]`", sym.kind.noun()));
                None
            }
            (Some(n), Some(ix)) => {
                let i = self.int_value(ix, "an index")?;
                if i < 0 || i as usize >= n {
                    self.errors.push(ix.span(), format!("index {i} is out of range for `{ident}`, a family of {n} (0..{n})"));
                    return None;
                }
                Some(i as usize)
            }
        }
    }

    fn unknown_name(&mut self, ident: &Ident, expected: &str) {
        let s = ident.to_string();
        let mut candidates: Vec<String> = self.consts.keys().chain(self.symbols.keys()).cloned().collect();
        for scope in &self.scopes {
            candidates.extend(scope.keys().cloned());
        }
        let best = candidates
            .iter()
            .map(|c| (edit_distance(&s, c), c))
            .filter(|(d, _)| *d <= 2)
            .min();
        let hint = match best {
            Some((_, c)) => format!("; did you mean `{c}`?"),
            None => String::new(),
        };
        self.errors.push(ident.span(), format!("unknown name `{s}`: expected {expected}{hint}"));
    }

    fn dynamics(&mut self, d: &Dynamics, dt: Option<f64>) -> Option<(Vec<Id>, Option<Vec<Id>>)> {
        let nx = self.counts[0];
        let (expected_op, other_op) = match d.kind {
            DynamicsKind::Ode { .. } => ("der", "next"),
            DynamicsKind::Discrete => ("next", "der"),
        };
        let mut rhs: Vec<Option<Id>> = vec![None; nx];
        let body = &d.body;
        let mut handler = |l: &mut Self, stmt: &Stmt| match stmt {
            Stmt::Equation { op, target, value } => {
                if *op != expected_op {
                    l.errors.push(
                        op.span(),
                        format!(
                            "`{op}(..)` does not fit `dynamics {}`; write `{expected_op}(x) = ..`",
                            if other_op == "der" { "discrete" } else { "ode" }
                        ),
                    );
                    return;
                }
                let target_sym = l.symbol_ref(target);
                let value = l.expr(value, Ctx::Stage("dynamics"));
                let Some((kind, index)) = target_sym else { return };
                if kind != SymbolKind::State {
                    l.errors.push(target.span(), format!("`{op}(..)` takes a state; this is a {}", kind.noun()));
                    return;
                }
                if rhs[index].is_some() {
                    l.errors.push(target.span(), format!("state `{}` has two equations", l.names[0][index]));
                    return;
                }
                if let Some(v) = value {
                    rhs[index] = Some(v);
                }
            }
            Stmt::Row { span, .. } => l.errors.push(*span, format!("expected an equation `{expected_op}(x) = ..;`")),
            _ => {}
        };
        self.rows(body, Ctx::Stage("dynamics"), &mut handler);
        let missing: Vec<String> = (0..nx).filter(|&i| rhs[i].is_none()).map(|i| self.names[0][i].clone()).collect();
        if !missing.is_empty() && self.errors.is_empty() {
            self.errors.push(
                d.keyword.span(),
                format!("no equation for state{} {}: every state needs one", if missing.len() > 1 { "s" } else { "" }, missing.iter().map(|m| format!("`{m}`")).collect::<Vec<_>>().join(", ")),
            );
        }
        if !missing.is_empty() {
            return None;
        }
        let f: Vec<Id> = rhs.into_iter().map(|r| r.unwrap()).collect();
        match &d.kind {
            DynamicsKind::Discrete => Some((f, None)),
            DynamicsKind::Ode { integrator, steps } => {
                let steps = match steps {
                    None => 1,
                    Some(e) => match self.int_value(e, "the number of integrator steps") {
                        Some(n) if (1..=1000).contains(&n) => n as usize,
                        Some(n) => {
                            self.errors.push(e.span(), format!("`steps` must be between 1 and 1000, found {n}"));
                            return None;
                        }
                        None => return None,
                    },
                };
                let dt = dt?;
                let next = self.discretize(&f, *integrator, dt / steps as f64, steps);
                Some((next, Some(f)))
            }
        }
    }

    /// One sample of the ODE through the integrator, as expressions in the
    /// state at the start of the interval.
    fn discretize(&mut self, f: &[Id], integrator: Integrator, h: f64, steps: usize) -> Vec<Id> {
        let nx = f.len();
        let g = &mut self.g;
        let mut x: Vec<Id> = (0..nx).map(|i| g.var(i)).collect();
        let eval = |g: &mut Graph, at: &[Id]| -> Vec<Id> {
            let subst: Vec<Option<Id>> = at.iter().map(|&a| Some(a)).collect();
            g.substitute(f, &subst)
        };
        let axpy = |g: &mut Graph, x: &[Id], a: f64, k: &[Id]| -> Vec<Id> {
            let c = g.constant(a);
            x.iter()
                .zip(k)
                .map(|(&xi, &ki)| {
                    let t = g.mul(c, ki);
                    g.add(xi, t)
                })
                .collect()
        };
        for _ in 0..steps {
            x = match integrator {
                Integrator::Euler => {
                    let k = eval(g, &x);
                    axpy(g, &x, h, &k)
                }
                Integrator::Rk4 => {
                    let k1 = eval(g, &x);
                    let x2 = axpy(g, &x, h / 2.0, &k1);
                    let k2 = eval(g, &x2);
                    let x3 = axpy(g, &x, h / 2.0, &k2);
                    let k3 = eval(g, &x3);
                    let x4 = axpy(g, &x, h, &k3);
                    let k4 = eval(g, &x4);
                    let sixth = g.constant(h / 6.0);
                    let two = g.constant(2.0);
                    (0..nx)
                        .map(|i| {
                            let a = g.mul(two, k2[i]);
                            let b = g.mul(two, k3[i]);
                            let s1 = g.add(k1[i], a);
                            let s2 = g.add(b, k4[i]);
                            let s = g.add(s1, s2);
                            let t = g.mul(sixth, s);
                            g.add(x[i], t)
                        })
                        .collect()
                }
            };
        }
        x
    }

    /// An expression into a node. Returns `None` after reporting an error.
    fn expr(&mut self, e: &Expr, ctx: Ctx) -> Option<Id> {
        match e {
            Expr::Lit(l) => match &l.lit {
                Lit::Int(i) => match i.base10_parse::<f64>() {
                    Ok(v) => Some(self.g.constant(v)),
                    Err(err) => {
                        self.errors.push(i.span(), err);
                        None
                    }
                },
                Lit::Float(f) => match f.base10_parse::<f64>() {
                    Ok(v) => Some(self.g.constant(v)),
                    Err(err) => {
                        self.errors.push(f.span(), err);
                        None
                    }
                },
                other => {
                    self.errors.push(other.span(), "expected a number");
                    None
                }
            },
            Expr::Paren(p) => self.expr(&p.expr, ctx),
            Expr::Group(g) => self.expr(&g.expr, ctx),
            Expr::Path(p) => {
                let Some(ident) = p.path.get_ident() else {
                    self.errors.push(p.span(), "expected a name");
                    return None;
                };
                let s = ident.to_string();
                if let Some(id) = self.lookup_local(&s) {
                    return Some(id);
                }
                if let Some((id, _)) = self.consts.get(&s) {
                    return Some(*id);
                }
                if s == "PI" || s == "pi" {
                    return Some(self.g.constant(std::f64::consts::PI));
                }
                if let Some(sym) = self.symbols.get(&s).cloned() {
                    let i = self.element(ident, &sym, None)?;
                    return self.symbol_node(ident.span(), &s, &sym, i, ctx);
                }
                self.unknown_name(ident, "a state, control, parameter, constant or `let` binding");
                None
            }
            Expr::Index(ix) => {
                let Expr::Path(p) = &*ix.expr else {
                    self.errors.push(ix.expr.span(), "only a declared family can be indexed: `x[i]`");
                    return None;
                };
                let Some(ident) = p.path.get_ident() else {
                    self.errors.push(p.span(), "expected a name");
                    return None;
                };
                let s = ident.to_string();
                let Some(sym) = self.symbols.get(&s).cloned() else {
                    if self.lookup_local(&s).is_some() || self.consts.contains_key(&s) {
                        self.errors.push(ix.span(), format!("`{s}` is a scalar; only a declared family can be indexed"));
                    } else {
                        self.unknown_name(ident, "a state, control or parameter family");
                    }
                    return None;
                };
                let i = self.element(ident, &sym, Some(&ix.index))?;
                let name = format!("{s}[{i}]");
                self.symbol_node(ident.span(), &name, &sym, i, ctx)
            }
            Expr::Unary(u) => {
                let a = self.expr(&u.expr, ctx)?;
                match u.op {
                    syn::UnOp::Neg(_) => Some(self.g.neg(a)),
                    _ => {
                        self.errors.push(u.span(), "unsupported operator; expected `-x`");
                        None
                    }
                }
            }
            Expr::Binary(b) => {
                use syn::BinOp::*;
                let op_err = |l: &mut Self, msg: &str| {
                    l.errors.push(b.op.span(), msg);
                    None
                };
                match b.op {
                    BitXor(_) => {
                        return op_err(
                            self,
                            "`^` is exclusive or in Rust and binds looser than `+`; write powers as `x.powi(2)`, `pow(x, 2)` or `sq(x)`",
                        )
                    }
                    Add(_) | Sub(_) | Mul(_) | Div(_) => {}
                    Lt(_) | Le(_) | Gt(_) | Ge(_) | Eq(_) | Ne(_) => {
                        return op_err(self, "a comparison belongs in an `if` condition or a constraint row `lo <= g <= hi;`")
                    }
                    _ => return op_err(self, "unsupported operator; expected `+`, `-`, `*` or `/`"),
                }
                let l = self.expr(&b.left, ctx);
                let r = self.expr(&b.right, ctx);
                let (l, r) = (l?, r?);
                Some(match b.op {
                    Add(_) => self.g.add(l, r),
                    Sub(_) => self.g.sub(l, r),
                    Mul(_) => self.g.mul(l, r),
                    _ => self.g.div(l, r),
                })
            }
            Expr::Call(c) => {
                let Expr::Path(p) = &*c.func else {
                    self.errors.push(c.func.span(), "expected a function name");
                    return None;
                };
                let Some(ident) = p.path.get_ident() else {
                    self.errors.push(p.span(), "expected a function name");
                    return None;
                };
                let args: Vec<&Expr> = c.args.iter().collect();
                self.call(ident, &args, ctx)
            }
            Expr::MethodCall(m) => {
                let mut args: Vec<&Expr> = vec![&m.receiver];
                args.extend(m.args.iter());
                self.call(&m.method, &args, ctx)
            }
            Expr::If(i) => self.if_expr(i, ctx),
            Expr::Block(b) if b.block.stmts.len() == 1 => match &b.block.stmts[0] {
                syn::Stmt::Expr(inner, None) => self.expr(inner, ctx),
                _ => {
                    self.errors.push(b.span(), "expected a single expression in braces");
                    None
                }
            },
            other => {
                self.errors.push(
                    other.span(),
                    "unsupported expression; expected numbers, names, `x[i]`, `+ - * /`, function calls or `if c { a } else { b }`",
                );
                None
            }
        }
    }

    fn symbol_node(&mut self, span: Span, name: &str, sym: &Symbol, i: usize, ctx: Ctx) -> Option<Id> {
        match (ctx, sym.kind) {
            (Ctx::Const(what), _) => {
                self.errors.push(
                    span,
                    format!("{what} must be a compile-time constant, but `{name}` is a {}", sym.kind.noun()),
                );
                None
            }
            (Ctx::Terminal("measurement"), SymbolKind::Control) => {
                self.errors.push(
                    span,
                    format!("input `{name}` cannot appear in the measurement function: it is a function of the states (and parameters)"),
                );
                None
            }
            (Ctx::Terminal(block), SymbolKind::Control) => {
                self.errors.push(
                    span,
                    format!("control `{name}` cannot appear in `{block}`: the terminal stage has no control"),
                );
                None
            }
            _ => {
                let base = match sym.kind {
                    SymbolKind::State => 0,
                    SymbolKind::Control => self.counts[0],
                    SymbolKind::Param => self.counts[0] + self.counts[1],
                };
                Some(self.g.var(base + sym.offset + i))
            }
        }
    }

    fn call(&mut self, ident: &Ident, args: &[&Expr], ctx: Ctx) -> Option<Id> {
        let name = ident.to_string();
        let arity = FUNCTIONS_1
            .iter()
            .find(|(n, _)| *n == name)
            .map(|_| 1)
            .or_else(|| FUNCTIONS_OTHER.iter().find(|(n, _)| *n == name).map(|(_, a)| *a));
        let Some(arity) = arity else {
            if NOT_DIFFERENTIABLE.contains(&name.as_str()) {
                self.errors.push(
                    ident.span(),
                    format!("`{name}` is not differentiable, and the solver needs derivatives; use `if c {{ a }} else {{ b }}` or a smooth approximation such as `sabs(x, eps)`"),
                );
            } else {
                self.errors.push(ident.span(), format!("unsupported function `{name}`; supported: {SUPPORTED}"));
            }
            return None;
        };
        if args.len() != arity {
            self.errors.push(
                ident.span(),
                format!(
                    "`{name}` takes {arity} argument{}, found {}",
                    if arity == 1 { "" } else { "s" },
                    args.len()
                ),
            );
            return None;
        }
        if name == "powi" {
            let base = self.expr(args[0], ctx);
            let n = self.int_value(args[1], "the exponent of `powi`");
            let (base, n) = (base?, n?);
            return Some(self.g.powi(base, n as i32));
        }
        let vals: Vec<Option<Id>> = args.iter().map(|a| self.expr(a, ctx)).collect();
        if vals.iter().any(|v| v.is_none()) {
            return None;
        }
        let v: Vec<Id> = vals.into_iter().map(|v| v.unwrap()).collect();
        if let Some((_, op)) = FUNCTIONS_1.iter().find(|(n, _)| *n == name) {
            return Some(self.g.unary(*op, v[0]));
        }
        Some(match name.as_str() {
            "atan2" => self.g.atan2(v[0], v[1]),
            "pow" | "powf" => self.g.pow(v[0], v[1]),
            "sq" => self.g.powi(v[0], 2),
            "sabs" => {
                let sq = self.g.powi(v[0], 2);
                let s = self.g.add(sq, v[1]);
                self.g.unary(Op1::Sqrt, s)
            }
            _ => unreachable!("every function of the table is handled"),
        })
    }

    fn if_expr(&mut self, i: &syn::ExprIf, ctx: Ctx) -> Option<Id> {
        let cond = &*i.cond;
        let Expr::Binary(b) = cond else {
            self.errors.push(cond.span(), "expected a comparison `a < b`, `a <= b`, `a > b` or `a >= b`");
            return None;
        };
        let cmp = match b.op {
            syn::BinOp::Lt(_) => Cmp::Lt,
            syn::BinOp::Le(_) => Cmp::Le,
            syn::BinOp::Gt(_) => Cmp::Gt,
            syn::BinOp::Ge(_) => Cmp::Ge,
            _ => {
                self.errors.push(b.op.span(), "expected a comparison `<`, `<=`, `>` or `>=`");
                return None;
            }
        };
        let Some((_, else_branch)) = &i.else_branch else {
            self.errors.push(i.if_token.span, "an `if` expression needs an `else` branch");
            return None;
        };
        let then_expr = match i.then_branch.stmts.as_slice() {
            [syn::Stmt::Expr(e, None)] => e,
            _ => {
                self.errors.push(i.then_branch.span(), "expected a single expression in the `if` branch");
                return None;
            }
        };
        let a = self.expr(&b.left, ctx);
        let bb = self.expr(&b.right, ctx);
        let t = self.expr(then_expr, ctx);
        let e = self.expr(else_branch, ctx);
        let (a, bb, t, e) = (a?, bb?, t?, e?);
        Some(self.g.select(cmp, a, bb, t, e))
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

fn article(noun: &str) -> String {
    match noun.chars().next() {
        Some('a' | 'e' | 'i' | 'o' | 'u') => format!("an {noun}"),
        _ => format!("a {noun}"),
    }
}

fn is_reserved(name: &str) -> bool {
    FUNCTIONS_1.iter().any(|(n, _)| *n == name) || FUNCTIONS_OTHER.iter().any(|(n, _)| *n == name)
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1];
        for (j, cb) in b.iter().enumerate() {
            let cost = if ca == *cb { 0 } else { 1 };
            cur.push((prev[j] + cost).min(prev[j + 1] + 1).min(cur[j] + 1));
        }
        prev = cur;
    }
    prev[b.len()]
}
