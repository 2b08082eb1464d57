//! The dynamics: the equations checked (one per state), and an ODE
//! discretized through its integrator (explicit Euler or RK4, `steps` per
//! sample) into the discrete map the solvers use.

use super::{Ctx, Lowerer};
use crate::ast::*;
use crate::sym::{Graph, Id};
use syn::spanned::Spanned;

impl Lowerer {
    pub(super) fn dynamics(&mut self, d: &Dynamics, dt: Option<f64>) -> Option<(Vec<Id>, Option<Vec<Id>>)> {
        let nx = self.declared.nx();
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
                    l.errors.push(target.span(), format!("state `{}` has two equations", l.declared.states[index]));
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
        let missing: Vec<String> = (0..nx).filter(|&i| rhs[i].is_none()).map(|i| self.declared.states[i].clone()).collect();
        if !missing.is_empty() && self.errors.is_empty() {
            self.errors.push(
                d.keyword.span(),
                format!(
                    "no equation for state{} {}: every state needs one",
                    if missing.len() > 1 { "s" } else { "" },
                    missing.iter().map(|m| format!("`{m}`")).collect::<Vec<_>>().join(", ")
                ),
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
    pub(super) fn discretize(&mut self, f: &[Id], integrator: Integrator, h: f64, steps: usize) -> Vec<Id> {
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
}
