//! The syntax tree into a [`Model`]: names resolved (`symbols`), constants
//! evaluated (`values`), loops unrolled and rows checked (`rows`),
//! expressions into the graph (`expr`), the ODE discretized through its
//! integrator (`integrators`), an estimator's residuals formed (`mhe`), and
//! the Jacobians each solver function needs derived. Every error is
//! collected, to be reported at once.

mod expr;
mod integrators;
mod mhe;
mod rows;
mod symbols;
mod values;

#[cfg(test)]
mod tests;

use crate::ast::*;
use crate::errors::Errors;
use crate::sym::{Graph, Id};
use proc_macro2::Span;
use std::collections::HashMap;
use symbols::{Declared, Symbol};
use syn::spanned::Spanned;
use syn::Ident;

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

/// The Hessians of the stage and terminal Lagrangians in `(x, u)` and `x`
/// (lower triangles, see [`Lowerer::hessians`]).
pub struct Hessians {
    pub stage: Vec<Vec<Id>>,
    pub terminal: Vec<Vec<Id>>,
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
    /// The general stage and terminal costs (one value each, zero when
    /// not declared), and whether they were declared.
    pub stage_cost: Function,
    pub terminal_cost: Function,
    pub has_stage_cost: bool,
    pub has_terminal_cost: bool,
    /// The Lagrangians' Hessians; `None` where the graph would outgrow
    /// its budget with either.
    pub hessians: Option<Hessians>,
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

struct Lowerer {
    g: Graph,
    errors: Errors,
    consts: HashMap<String, (Id, Span)>,
    /// Constant arrays, `const c = [..];`, indexed by compile-time integers.
    const_arrays: HashMap<String, (Vec<Id>, Span)>,
    symbols: HashMap<String, Symbol>,
    /// The declared scalars of each kind, in order.
    declared: Declared,
    /// `let` bindings and loop variables, innermost last.
    scopes: Vec<HashMap<String, Id>>,
    /// Loop iterations unrolled so far.
    unrolled: usize,
    /// The nodes the graph may hold: [`MAX_NODES`], smaller in the tests.
    max_nodes: usize,
}

/// What the blocks declare (pass 2).
#[derive(Default)]
struct Blocks {
    /// The discrete map `next`, and the ODE's right-hand side if there is one.
    dynamics: Option<(Vec<Id>, Option<Vec<Id>>)>,
    dt: Option<f64>,
    stage_res: Vec<Id>,
    term_res: Vec<Id>,
    stage_cost: Vec<Id>,
    term_cost: Vec<Id>,
    stage_angles: Vec<bool>,
    term_angles: Vec<bool>,
    meas: Vec<Id>,
    meas_angles: Vec<bool>,
    meas_huber: Vec<f64>,
    path: Vec<Constraint>,
    terminal: Vec<Constraint>,
    x_bounds: Vec<Option<(f64, f64)>>,
    u_bounds: Vec<Option<(f64, f64)>>,
    path_with_terminal: Option<Span>,
}

/// Loop iterations a declaration may unroll in all (nested loops multiply).
const MAX_UNROLLED: usize = 100_000;
/// Scalars a family may hold.
const MAX_FAMILY: usize = 10_000;
/// Nodes of the expression graph a declaration may build.
const MAX_NODES: usize = 2_000_000;

/// Items given at most once, by keyword, with where they were given.
type Seen = HashMap<&'static str, Span>;

pub fn lower(problem: &Problem) -> Result<Model, syn::Error> {
    lower_within(problem, MAX_NODES)
}

/// [`lower`] with a graph of at most `max_nodes` nodes.
fn lower_within(problem: &Problem, max_nodes: usize) -> Result<Model, syn::Error> {
    let mut l = Lowerer::new(max_nodes);
    let model = l.run(problem);
    l.errors.into_result()?;
    Ok(model.expect("a model without errors"))
}

impl Lowerer {
    fn new(max_nodes: usize) -> Self {
        Lowerer {
            g: Graph::new(),
            errors: Errors::default(),
            consts: HashMap::new(),
            const_arrays: HashMap::new(),
            symbols: HashMap::new(),
            declared: Declared::default(),
            scopes: Vec::new(),
            unrolled: 0,
            max_nodes,
        }
    }

    /// Whether the graph holds more nodes than it may.
    fn over_budget(&self) -> bool {
        self.g.len() > self.max_nodes
    }

    fn run(&mut self, problem: &Problem) -> Option<Model> {
        let mut seen_items = Seen::new();
        let horizon = self.declare(problem, &mut seen_items);
        let (nx, nu) = (self.declared.nx(), self.declared.nu());
        if nx == 0 {
            self.errors.push(problem.name.span(), "the problem declares no state: add `state x, y;`");
        }
        let mut b = self.blocks(problem, &mut seen_items, nx, nu);
        if let Some(span) = b.path_with_terminal {
            self.extend_to_terminal(span, &b.path, &mut b.terminal);
        }
        let nmeas = b.meas.len();
        if problem.kind == Kind::Mhe {
            self.mhe_residuals(problem, &seen_items, &mut b, nx, nu);
        }
        self.check_complete(problem, &seen_items, &b);
        if self.over_budget() {
            self.errors.push(problem.name.span(), format!("the declaration's expressions build more than {} nodes", self.max_nodes));
        }
        if !self.errors.is_empty() {
            return None;
        }
        let (next, ode) = b.dynamics.take()?;
        let horizon = horizon.unwrap_or_else(|| {
            self.errors.push(problem.name.span(), "the problem has no horizon: add `horizon = 20;`");
            0
        });
        if !self.errors.is_empty() {
            return None;
        }
        Some(self.model(b, next, ode, horizon, nmeas))
    }

    /// Pass 1: the declarations (constants in order, then symbols), so
    /// that blocks may use any symbol whatever the order of items; returns
    /// the horizon.
    fn declare(&mut self, problem: &Problem, seen_items: &mut Seen) -> Option<usize> {
        let mut horizon = None;
        for item in &problem.items {
            match item {
                Item::Const(decls) => {
                    for d in decls {
                        self.declare_const(&d.name, &d.value);
                    }
                }
                Item::Symbols { kind, decls, .. } => {
                    for d in decls {
                        let len = match &d.len {
                            None => None,
                            Some(e) => match self.int_value(e, "a family's length") {
                                Some(n) if n > MAX_FAMILY as i64 => {
                                    self.errors.push(e.span(), format!("a family holds at most {MAX_FAMILY} scalars, found {n}"));
                                    None
                                }
                                Some(n) if n > 0 => Some(n as usize),
                                Some(n) => {
                                    self.errors.push(e.span(), format!("a family needs a positive length, found {n}"));
                                    None
                                }
                                None => None,
                            },
                        };
                        if self.check_fresh(&d.name) {
                            let names = self.declared.of(*kind);
                            let offset = names.len();
                            for i in 0..len.unwrap_or(1) {
                                names.push(match len {
                                    Some(_) => format!("{}[{i}]", d.name),
                                    None => d.name.to_string(),
                                });
                            }
                            self.symbols.insert(d.name.to_string(), Symbol { kind: *kind, offset, len, span: d.name.span() });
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
        horizon
    }

    /// Pass 2: the blocks.
    fn blocks(&mut self, problem: &Problem, seen_items: &mut Seen, nx: usize, nu: usize) -> Blocks {
        let mut b = Blocks { x_bounds: vec![None; nx], u_bounds: vec![None; nu], ..Blocks::default() };
        for item in &problem.items {
            match item {
                Item::Dynamics(d) => {
                    if let Some(prev) = seen_items.insert("dynamics", d.keyword.span()) {
                        self.duplicate_item(&d.keyword, prev);
                        continue;
                    }
                    b.dt = d.dt.as_ref().and_then(|e| self.positive_value(e, "the sample time `dt`"));
                    b.dynamics = self.dynamics(d, b.dt);
                }
                Item::Block { kind, keyword, options, body } => {
                    if let Some(prev) = seen_items.insert(kind.keyword(), keyword.span()) {
                        self.duplicate_item(keyword, prev);
                        continue;
                    }
                    for opt in options {
                        if *kind == BlockKind::PathConstraints && opt == "with_terminal" {
                            b.path_with_terminal = Some(opt.span());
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
                            l.residual_row(stmt, Ctx::Stage("stage_residual"), &mut b.stage_res, &mut b.stage_angles, None)
                        }),
                        BlockKind::TerminalResidual => self.rows(body, Ctx::Terminal("terminal_residual"), &mut |l, stmt| {
                            l.residual_row(stmt, Ctx::Terminal("terminal_residual"), &mut b.term_res, &mut b.term_angles, None)
                        }),
                        BlockKind::StageCost => self.rows(body, Ctx::Stage("stage_cost"), &mut |l, stmt| {
                            l.cost_row(stmt, Ctx::Stage("stage_cost"), &mut b.stage_cost)
                        }),
                        BlockKind::TerminalCost => self.rows(body, Ctx::Terminal("terminal_cost"), &mut |l, stmt| {
                            l.cost_row(stmt, Ctx::Terminal("terminal_cost"), &mut b.term_cost)
                        }),
                        BlockKind::Measurement => self.rows(body, Ctx::Terminal("measurement"), &mut |l, stmt| {
                            l.residual_row(stmt, Ctx::Terminal("measurement"), &mut b.meas, &mut b.meas_angles, Some(&mut b.meas_huber))
                        }),
                        BlockKind::PathConstraints => self.rows(body, Ctx::Stage("path_constraints"), &mut |l, stmt| {
                            l.constraint_row(stmt, Ctx::Stage("path_constraints"), &mut b.path)
                        }),
                        BlockKind::TerminalConstraints => self.rows(body, Ctx::Terminal("terminal_constraints"), &mut |l, stmt| {
                            l.constraint_row(stmt, Ctx::Terminal("terminal_constraints"), &mut b.terminal)
                        }),
                        BlockKind::Bounds => {
                            self.rows(body, Ctx::Const("bounds"), &mut |l, stmt| l.bound_row(stmt, &mut b.x_bounds, &mut b.u_bounds))
                        }
                    }
                }
                _ => {}
            }
        }
        b
    }

    /// The errors of a declaration that lacks an item it needs.
    fn check_complete(&mut self, problem: &Problem, seen_items: &Seen, b: &Blocks) {
        if !seen_items.contains_key("dynamics") {
            self.errors.push(
                problem.name.span(),
                "the problem has no `dynamics`: add `dynamics ode(rk4, dt = ..) { der(x) = ..; }` or `dynamics discrete { next(x) = ..; }`",
            );
        }
        let objective_blocks = ["stage_residual", "terminal_residual", "stage_cost", "terminal_cost"];
        let declares_objective = objective_blocks.iter().any(|k| seen_items.contains_key(k)) || problem.kind == Kind::Mhe;
        let empty = b.stage_res.is_empty() && b.term_res.is_empty() && b.stage_cost.is_empty() && b.term_cost.is_empty();
        if !declares_objective || (self.errors.is_empty() && empty) {
            self.errors.push(
                problem.name.span(),
                "the problem has no objective: add `stage_residual { .. }` and/or `terminal_residual { .. }` (least-squares rows), \
                 or `stage_cost { .. }` / `terminal_cost { .. }` (any smooth expression)",
            );
        }
    }

    /// The model: every function with its Jacobians.
    fn model(&mut self, b: Blocks, next: Vec<Id>, ode: Option<Vec<Id>>, horizon: usize, nmeas: usize) -> Model {
        let (nx, nu) = (self.declared.nx(), self.declared.nu());
        let xu: Vec<usize> = (0..nx + nu).collect();
        let xs: Vec<usize> = (0..nx).collect();
        let dyn_fn = self.function(next, &xu, nx);
        let stage_fn = self.function(b.stage_res, &xu, nx);
        let term_fn = self.function(b.term_res, &xs, nx);
        let path_fn = self.function(b.path.iter().map(|c: &Constraint| c.g).collect(), &xu, nx);
        let terminal_fn = self.function(b.terminal.iter().map(|c: &Constraint| c.g).collect(), &xs, nx);
        let (has_stage_cost, has_terminal_cost) = (!b.stage_cost.is_empty(), !b.term_cost.is_empty());
        let stage_sum = self.sum(&b.stage_cost);
        let terminal_sum = self.sum(&b.term_cost);
        let stage_cost = self.function(vec![stage_sum], &xu, nx);
        let terminal_cost = self.function(vec![terminal_sum], &xs, nx);
        let base = nx + nu + self.declared.params.len();
        let stage_parts = [&stage_fn.values[..], &[stage_sum], &dyn_fn.values, &path_fn.values];
        let stage_hessian = self.hessians(&stage_parts, &xu, base);
        let terminal_parts = [&term_fn.values[..], &[terminal_sum], &terminal_fn.values];
        let terminal_hessian = stage_hessian.as_ref().and_then(|_| self.hessians(&terminal_parts, &xs, base));
        let hessians = stage_hessian.zip(terminal_hessian).map(|(stage, terminal)| Hessians { stage, terminal });
        let unbounded = (f64::NEG_INFINITY, f64::INFINITY);
        Model {
            graph: std::mem::take(&mut self.g),
            horizon,
            dt: b.dt,
            state_names: std::mem::take(&mut self.declared.states),
            control_names: std::mem::take(&mut self.declared.controls),
            param_names: std::mem::take(&mut self.declared.params),
            ode,
            dynamics: dyn_fn,
            stage_residual: stage_fn,
            terminal_residual: term_fn,
            stage_cost,
            terminal_cost,
            has_stage_cost,
            has_terminal_cost,
            hessians,
            path: b.path,
            path_fn,
            terminal: b.terminal,
            terminal_fn,
            x_bounds: b.x_bounds.into_iter().map(|b| b.unwrap_or(unbounded)).collect(),
            u_bounds: b.u_bounds.into_iter().map(|b| b.unwrap_or(unbounded)).collect(),
            stage_angles: b.stage_angles,
            terminal_angles: b.term_angles,
            nmeas,
            measurement_huber: b.meas_huber,
        }
    }

    /// Values and Jacobians, split into the state and control columns.
    fn function(&mut self, values: Vec<Id>, vars: &[usize], nx: usize) -> Function {
        let jac = self.g.jacobian(&values, vars, &values);
        let jac_x = jac.iter().map(|row| row[..nx].to_vec()).collect();
        let jac_u = jac.iter().map(|row| row[nx..].to_vec()).collect();
        Function { values, jac_x, jac_u }
    }

    fn sum(&mut self, terms: &[Id]) -> Id {
        terms.iter().fold(Graph::ZERO, |acc, &t| self.g.add(acc, t))
    }

    /// The Hessian in `vars` of the Lagrangian `sum_i lambda_i f_i` over
    /// the values `f` of `parts` in order, each `lambda_i` the variable
    /// `base + i` (emitted as the multiplier argument `lam`). `None`, and
    /// the graph as it was, when it would outgrow its budget: the model
    /// then has no exact Hessian, and Gauss-Newton still works.
    fn hessians(&mut self, parts: &[&[Id]], vars: &[usize], base: usize) -> Option<Vec<Vec<Id>>> {
        let before = self.g.len();
        let mut lagrangian = Graph::ZERO;
        for (i, &f) in parts.iter().flat_map(|p| p.iter()).enumerate() {
            let lambda = self.g.var(base + i);
            let term = self.g.mul(lambda, f);
            lagrangian = self.g.add(lagrangian, term);
        }
        let h = self.g.hessian(lagrangian, vars);
        if self.over_budget() {
            self.g.truncate(before);
            return None;
        }
        Some(h)
    }

    fn duplicate_item(&mut self, keyword: &Ident, _prev: Span) {
        self.errors.push(keyword.span(), format!("`{keyword}` is given twice; give it once"));
    }
}
