//! Expressions into the graph: operators, names, calls of the language's
//! functions, and `if` (differentiated along the branch taken).

use super::{Ctx, Lowerer};
use crate::functions::{self, Lowering};
use crate::sym::{Cmp, Id};
use syn::spanned::Spanned;
use syn::{Expr, Ident, Lit};

impl Lowerer {
    /// An expression into a node. Returns `None` after reporting an error.
    pub(super) fn expr(&mut self, e: &Expr, ctx: Ctx) -> Option<Id> {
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
                if let Some((ids, _)) = self.const_arrays.get(&s) {
                    let n = ids.len();
                    self.errors.push(ident.span(), format!("`{s}` is a constant array of {n}; index it: `{s}[i]`"));
                    return None;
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
                if let Some((ids, _)) = self.const_arrays.get(&s).cloned() {
                    let i = self.int_value(&ix.index, "an index")?;
                    let n = ids.len();
                    if i < 0 || i as usize >= n {
                        self.errors.push(ix.index.span(), format!("index {i} is out of range for `{s}`, a constant array of {n} (0..{n})"));
                        return None;
                    }
                    return Some(ids[i as usize]);
                }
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
                if matches!(b.op, Div(_)) && self.g.as_const(r) == Some(0.0) {
                    self.errors.push(b.right.span(), "division by zero: the divisor is the constant 0");
                    return None;
                }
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

    pub(super) fn call(&mut self, ident: &Ident, args: &[&Expr], ctx: Ctx) -> Option<Id> {
        let name = ident.to_string();
        let Some(f) = functions::find(&name) else {
            if functions::NOT_DIFFERENTIABLE.contains(&name.as_str()) {
                self.errors.push(
                    ident.span(),
                    format!("`{name}` is not differentiable, and the solver needs derivatives; use `if c {{ a }} else {{ b }}` or a smooth approximation such as `sabs(x, eps)`"),
                );
            } else {
                self.errors.push(ident.span(), format!("unsupported function `{name}`; supported: {}", functions::supported()));
            }
            return None;
        };
        let arity = f.arity;
        if args.len() != arity {
            self.errors
                .push(ident.span(), format!("`{name}` takes {arity} argument{}, found {}", if arity == 1 { "" } else { "s" }, args.len()));
            return None;
        }
        if let Lowering::IntegerPower = f.lowering {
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
        Some(match &f.lowering {
            Lowering::Unary(op) => self.g.unary(*op, v[0]),
            Lowering::Nodes(build) => build(&mut self.g, &v),
            Lowering::IntegerPower => unreachable!("handled above"),
        })
    }

    pub(super) fn if_expr(&mut self, i: &syn::ExprIf, ctx: Ctx) -> Option<Id> {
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
