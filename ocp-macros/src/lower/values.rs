//! Compile-time values: the horizon, constants, integers, positive and
//! nonnegative numbers.

use super::{Ctx, Lowerer};
use syn::spanned::Spanned;
use syn::{Expr, Ident, Lit};

impl Lowerer {
    /// `const name = value;`: a number, or an array of numbers `[a, b, ..]`.
    pub(super) fn declare_const(&mut self, name: &Ident, value: &Expr) {
        let mut inner = value;
        while let Expr::Group(g) = inner {
            inner = &g.expr;
        }
        if let Expr::Array(arr) = inner {
            if arr.elems.is_empty() {
                self.errors.push(arr.span(), "a constant array needs at least one element");
                return;
            }
            let values: Vec<Option<f64>> = arr.elems.iter().map(|e| self.const_value(e, "an element of a constant array")).collect();
            if values.iter().all(|v| v.is_some()) && self.check_fresh(name) {
                let ids = values.into_iter().map(|v| self.g.constant(v.expect("checked"))).collect();
                self.const_arrays.insert(name.to_string(), (ids, name.span()));
            }
            return;
        }
        if let Some(v) = self.const_value(value, "a constant") {
            if self.check_fresh(name) {
                let id = self.g.constant(v);
                self.consts.insert(name.to_string(), (id, name.span()));
            }
        }
    }

    pub(super) fn horizon(&mut self, value: &Expr) -> Option<usize> {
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
                self.errors.push(value.span(), "the horizon must be a positive integer literal, the number of intervals: `horizon = 20;`");
                None
            }
        }
    }

    pub(super) fn const_value(&mut self, e: &Expr, what: &'static str) -> Option<f64> {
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

    pub(super) fn positive_value(&mut self, e: &Expr, what: &'static str) -> Option<f64> {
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
    pub(super) fn int_value(&mut self, e: &Expr, what: &'static str) -> Option<i64> {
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

    pub(super) fn nonneg_value(&mut self, e: &Expr, what: &'static str) -> Option<f64> {
        let v = self.const_value(e, what)?;
        if v >= 0.0 {
            Some(v)
        } else {
            self.errors.push(e.span(), format!("{what} must not be negative, found {v}"));
            None
        }
    }

    /// True for expressions with no reference to a state, control or parameter.
    pub(super) fn is_constant_syntax(&self, e: &Expr) -> bool {
        match e {
            Expr::Lit(_) => true,
            Expr::Path(p) => p.path.get_ident().is_some_and(|i| {
                let s = i.to_string();
                self.consts.contains_key(&s) || self.lookup_local(&s).is_some() || s == "PI" || s == "pi"
            }),
            Expr::Index(ix) => match &*ix.expr {
                Expr::Path(p) => {
                    p.path.get_ident().is_some_and(|i| self.const_arrays.contains_key(&i.to_string())) && self.is_constant_syntax(&ix.index)
                }
                _ => false,
            },
            Expr::Unary(u) => self.is_constant_syntax(&u.expr),
            Expr::Binary(b) => self.is_constant_syntax(&b.left) && self.is_constant_syntax(&b.right),
            Expr::Paren(p) => self.is_constant_syntax(&p.expr),
            Expr::Call(c) => c.args.iter().all(|a| self.is_constant_syntax(a)),
            Expr::MethodCall(m) => self.is_constant_syntax(&m.receiver) && m.args.iter().all(|a| self.is_constant_syntax(a)),
            _ => false,
        }
    }
}
