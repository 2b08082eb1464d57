//! The language's functions, each in one table: the unary operations of
//! the expression graph (name, value, derivative; emitted as the `f64`
//! method of the same name) and the functions a declaration may call
//! (arity, and how a call becomes graph nodes). Lowering, the symbolic
//! engine and the emitter all read these tables, through `Op1`'s methods
//! defined here: a new function is an entry here (and an `Op1` variant in
//! `sym.rs` if it is a node of its own); the finite-difference test below
//! covers every entry.

use crate::sym::{Cmp, Graph, Id, Op1};

/// One unary operation: its name (the `f64` method the emitter calls, for
/// all but `Neg`), its value, and its derivative as graph nodes from the
/// argument `a` and the node's own value `v` (`tan' = 1 + tan^2`).
struct Unary {
    op: Op1,
    name: &'static str,
    eval: fn(f64) -> f64,
    derivative: fn(&mut Graph, Id, Id) -> Id,
}

static UNARY: &[Unary] = &[
    Unary { op: Op1::Neg, name: "neg", eval: |x| -x, derivative: |g, _, _| g.constant(-1.0) },
    Unary { op: Op1::Sin, name: "sin", eval: f64::sin, derivative: |g, a, _| g.unary(Op1::Cos, a) },
    Unary {
        op: Op1::Cos,
        name: "cos",
        eval: f64::cos,
        derivative: |g, a, _| {
            let s = g.unary(Op1::Sin, a);
            g.neg(s)
        },
    },
    Unary {
        op: Op1::Tan,
        name: "tan",
        eval: f64::tan,
        derivative: |g, _, v| {
            let t2 = g.powi(v, 2);
            g.add(Graph::ONE, t2)
        },
    },
    Unary { op: Op1::Asin, name: "asin", eval: f64::asin, derivative: |g, a, _| inverse_sqrt_one_minus_square(g, a) },
    Unary {
        op: Op1::Acos,
        name: "acos",
        eval: f64::acos,
        derivative: |g, a, _| {
            let r = inverse_sqrt_one_minus_square(g, a);
            g.neg(r)
        },
    },
    Unary {
        op: Op1::Atan,
        name: "atan",
        eval: f64::atan,
        derivative: |g, a, _| {
            let a2 = g.powi(a, 2);
            let den = g.add(Graph::ONE, a2);
            g.div(Graph::ONE, den)
        },
    },
    Unary { op: Op1::Sinh, name: "sinh", eval: f64::sinh, derivative: |g, a, _| g.unary(Op1::Cosh, a) },
    Unary { op: Op1::Cosh, name: "cosh", eval: f64::cosh, derivative: |g, a, _| g.unary(Op1::Sinh, a) },
    Unary {
        op: Op1::Tanh,
        name: "tanh",
        eval: f64::tanh,
        derivative: |g, _, v| {
            let t2 = g.powi(v, 2);
            g.sub(Graph::ONE, t2)
        },
    },
    Unary { op: Op1::Exp, name: "exp", eval: f64::exp, derivative: |_, _, v| v },
    Unary { op: Op1::Ln, name: "ln", eval: f64::ln, derivative: |g, a, _| g.div(Graph::ONE, a) },
    Unary {
        op: Op1::Sqrt,
        name: "sqrt",
        eval: f64::sqrt,
        derivative: |g, _, v| {
            let two = g.constant(2.0);
            let den = g.mul(two, v);
            g.div(Graph::ONE, den)
        },
    },
    Unary {
        op: Op1::Abs,
        name: "abs",
        eval: f64::abs,
        derivative: |g, a, _| {
            // sign(a), with sign(0) = 0.
            let zero = Graph::ZERO;
            let m1 = g.constant(-1.0);
            let pos = g.select(Cmp::Gt, a, zero, Graph::ONE, zero);
            g.select(Cmp::Lt, a, zero, m1, pos)
        },
    },
];

/// `1 / sqrt(1 - a^2)`, the derivative of `asin` (and of `-acos`).
fn inverse_sqrt_one_minus_square(g: &mut Graph, a: Id) -> Id {
    let a2 = g.powi(a, 2);
    let one_minus = g.sub(Graph::ONE, a2);
    let s = g.unary(Op1::Sqrt, one_minus);
    g.div(Graph::ONE, s)
}

impl Op1 {
    fn entry(self) -> &'static Unary {
        let e = &UNARY[self as usize];
        debug_assert_eq!(e.op, self, "UNARY is in the order of Op1");
        e
    }

    /// The name, and the `f64` method that computes it (except `neg`).
    pub fn name(self) -> &'static str {
        self.entry().name
    }

    /// The value at `x`.
    pub fn eval(self, x: f64) -> f64 {
        (self.entry().eval)(x)
    }

    /// The derivative at the argument `a`, as nodes of `g`; `value` is
    /// the node of the operation at `a` itself.
    pub fn derivative(self, g: &mut Graph, a: Id, value: Id) -> Id {
        (self.entry().derivative)(g, a, value)
    }
}

/// How a call becomes graph nodes.
pub enum Lowering {
    /// A unary node.
    Unary(Op1),
    /// `powi(x, n)`: the exponent is a compile-time integer.
    IntegerPower,
    /// Built from other nodes.
    Nodes(fn(&mut Graph, &[Id]) -> Id),
}

/// A function a declaration may call.
pub struct Function {
    pub name: &'static str,
    pub arity: usize,
    pub lowering: Lowering,
    /// How the error message for an unknown function lists it (`None`: an
    /// alias it does not list).
    pub listed_as: Option<&'static str>,
}

const fn unary(name: &'static str, op: Op1) -> Function {
    Function { name, arity: 1, lowering: Lowering::Unary(op), listed_as: Some(name) }
}

/// Every function of the language, in the order the error message lists them.
pub static FUNCTIONS: &[Function] = &[
    unary("sin", Op1::Sin),
    unary("cos", Op1::Cos),
    unary("tan", Op1::Tan),
    unary("asin", Op1::Asin),
    unary("acos", Op1::Acos),
    unary("atan", Op1::Atan),
    Function { name: "atan2", arity: 2, lowering: Lowering::Nodes(|g, v| g.atan2(v[0], v[1])), listed_as: Some("atan2") },
    unary("sinh", Op1::Sinh),
    unary("cosh", Op1::Cosh),
    unary("tanh", Op1::Tanh),
    unary("exp", Op1::Exp),
    unary("ln", Op1::Ln),
    unary("sqrt", Op1::Sqrt),
    unary("abs", Op1::Abs),
    Function {
        name: "sabs",
        arity: 2,
        lowering: Lowering::Nodes(|g, v| {
            let sq = g.powi(v[0], 2);
            let s = g.add(sq, v[1]);
            g.unary(Op1::Sqrt, s)
        }),
        listed_as: Some("sabs (smooth abs: sabs(x, eps) = sqrt(x^2 + eps))"),
    },
    Function { name: "sq", arity: 1, lowering: Lowering::Nodes(|g, v| g.powi(v[0], 2)), listed_as: Some("sq") },
    Function { name: "pow", arity: 2, lowering: Lowering::Nodes(|g, v| g.pow(v[0], v[1])), listed_as: Some("pow") },
    Function { name: "powf", arity: 2, lowering: Lowering::Nodes(|g, v| g.pow(v[0], v[1])), listed_as: None },
    Function { name: "powi", arity: 2, lowering: Lowering::IntegerPower, listed_as: Some("powi") },
];

/// Functions a user may expect that have no derivative the solver can use.
pub const NOT_DIFFERENTIABLE: &[&str] = &["floor", "ceil", "round", "trunc", "fract", "sign", "signum", "min", "max", "clamp"];

/// The function called `name`.
pub fn find(name: &str) -> Option<&'static Function> {
    FUNCTIONS.iter().find(|f| f.name == name)
}

/// The list of functions for an error message.
pub fn supported() -> String {
    FUNCTIONS.iter().filter_map(|f| f.listed_as).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_unary_table_is_in_the_order_of_op1() {
        for (i, e) in UNARY.iter().enumerate() {
            assert_eq!(e.op as usize, i, "{}", e.name);
        }
    }

    /// Every unary operation's derivative against central differences of
    /// its value, at points inside its domain.
    #[test]
    fn every_unary_derivative_matches_finite_differences() {
        for e in UNARY {
            let mut g = Graph::new();
            let x = g.var(0);
            let f = g.unary(e.op, x);
            let d = g.jacobian(&[f], &[0], &[f])[0][0];
            for at in [-0.7f64, -0.2, 0.3, 0.9] {
                let at = if e.op == Op1::Ln || e.op == Op1::Sqrt { at.abs() + 0.1 } else { at };
                let h = 1e-6;
                let fd = ((e.eval)(at + h) - (e.eval)(at - h)) / (2.0 * h);
                let exact = g.eval(&[d], &[at])[0];
                assert!((fd - exact).abs() < 1e-6 * (1.0 + exact.abs()), "{} at {at}: {exact} against {fd}", e.name);
            }
        }
    }

    #[test]
    fn every_function_is_found_by_its_name_and_the_list_is_the_documented_one() {
        for f in FUNCTIONS {
            assert!(std::ptr::eq(find(f.name).unwrap(), f));
        }
        assert_eq!(
            supported(),
            "sin, cos, tan, asin, acos, atan, atan2, sinh, cosh, tanh, exp, ln, sqrt, abs, \
             sabs (smooth abs: sabs(x, eps) = sqrt(x^2 + eps)), sq, pow, powi"
        );
    }
}
