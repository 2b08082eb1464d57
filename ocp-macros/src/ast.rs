//! The typed syntax tree of a declaration. Every piece keeps the span it came
//! from, so that later passes can point at it.

use proc_macro2::Span;
use syn::{Attribute, Expr, Ident, Visibility};

/// Which macro a declaration came from.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Kind {
    Ocp,
    /// `mhe!`: `window` for `horizon`, `input` for `control`, and the
    /// residuals built from `measurement` and the inputs.
    Mhe,
}

/// A whole `ocp!` or `mhe!` declaration.
pub struct Problem {
    pub kind: Kind,
    pub attrs: Vec<Attribute>,
    /// The path of the runtime crate in the emitted code: `::ocp_runtime`,
    /// or what `#[ocp(crate = "..")]` names (for a renamed dependency).
    pub runtime: syn::Path,
    pub vis: Visibility,
    pub name: Ident,
    pub items: Vec<Item>,
}

/// One top-level item of a declaration.
#[allow(
    clippy::large_enum_variant,
    reason = "a declaration has a few items, parsed once at compile time; boxing would only add noise to every match"
)]
pub enum Item {
    Horizon {
        keyword: Ident,
        value: Expr,
    },
    Const(Vec<ConstDecl>),
    Symbols {
        kind: SymbolKind,
        decls: Vec<SymbolDecl>,
    },
    Dynamics(Dynamics),
    /// `with_terminal` (on `path_constraints`): the state-only rows apply at stage `N` too.
    Block {
        kind: BlockKind,
        keyword: Ident,
        options: Vec<Ident>,
        body: Vec<Stmt>,
    },
}

pub struct ConstDecl {
    pub name: Ident,
    pub value: Expr,
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum SymbolKind {
    State,
    Control,
    Param,
}

impl SymbolKind {
    pub fn noun(self) -> &'static str {
        match self {
            SymbolKind::State => "state",
            SymbolKind::Control => "control",
            SymbolKind::Param => "parameter",
        }
    }
}

/// `x` or `x[3]` (an indexed family of three scalars).
pub struct SymbolDecl {
    pub name: Ident,
    pub len: Option<Expr>,
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum BlockKind {
    StageResidual,
    TerminalResidual,
    /// A general (economic) stage cost: the sum of its rows.
    StageCost,
    /// A general terminal cost: the sum of its rows.
    TerminalCost,
    /// `mhe!` only: the measurement function, one row per measured component.
    Measurement,
    Bounds,
    PathConstraints,
    TerminalConstraints,
}

impl BlockKind {
    pub fn keyword(self) -> &'static str {
        match self {
            BlockKind::StageResidual => "stage_residual",
            BlockKind::TerminalResidual => "terminal_residual",
            BlockKind::StageCost => "stage_cost",
            BlockKind::TerminalCost => "terminal_cost",
            BlockKind::Measurement => "measurement",
            BlockKind::Bounds => "bounds",
            BlockKind::PathConstraints => "path_constraints",
            BlockKind::TerminalConstraints => "terminal_constraints",
        }
    }
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Integrator {
    Euler,
    Rk4,
}

pub enum DynamicsKind {
    /// `dynamics ode(rk4, dt = .., steps = ..)`: `der(x) = ..` equations.
    Ode { integrator: Integrator, steps: Option<Expr> },
    /// `dynamics discrete(dt = ..)`: `next(x) = ..` equations.
    Discrete,
}

pub struct Dynamics {
    pub keyword: Ident,
    pub kind: DynamicsKind,
    pub dt: Option<Expr>,
    pub body: Vec<Stmt>,
}

/// The statements inside a block.
#[allow(
    clippy::large_enum_variant,
    reason = "a declaration has a few statements, parsed once at compile time; boxing would only add noise to every match"
)]
pub enum Stmt {
    /// `let name = expr;`
    Let { name: Ident, value: Expr },
    /// `for i in a..b { .. }` or `a..=b`.
    For { var: Ident, start: Expr, end: Expr, inclusive: bool, body: Vec<Stmt>, span: Span },
    /// `der(target) = value;` or `next(target) = value;`
    Equation { op: Ident, target: Expr, value: Expr },
    /// A residual row `expr;` (`angle expr;` for an angle, whose residual
    /// is wrapped; `huber(k)` before a measurement row for a robust
    /// penalty), a bound or a constraint `lo <= expr <= hi;`.
    Row { row: Row, soft: Option<Soft>, angle: Option<Ident>, huber: Option<Huber>, span: Span },
}

/// `huber(k)` on a measurement row: beyond `|r| = k` (in the row's units)
/// the residual is penalized linearly instead of quadratically.
pub struct Huber {
    pub keyword: Ident,
    pub threshold: Expr,
}

/// A row: a plain expression, or a chain of comparisons.
pub struct Row {
    pub parts: Vec<Expr>,
    /// The comparison between consecutive parts.
    pub ops: Vec<RowOp>,
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum RowOp {
    Le,
    Ge,
    Eq,
}

/// `soft(l1 = .., l2 = ..)` in front of a constraint: an exact (L1) and a
/// quadratic penalty on the constraint's slack.
pub struct Soft {
    pub keyword: Ident,
    pub l1: Option<Expr>,
    pub l2: Option<Expr>,
}
