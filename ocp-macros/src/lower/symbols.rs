//! Names: the declared states, controls and parameters (each kind its own
//! table), constants and local bindings, their checks and the hints of an
//! unknown name.

use super::{Ctx, Lowerer};
use crate::ast::SymbolKind;
use crate::errors::{article, edit_distance};
use crate::functions;
use crate::sym::Id;
use proc_macro2::Span;
use syn::spanned::Spanned;
use syn::{Expr, Ident};

/// A declared name: a scalar or a family of one kind.
#[derive(Clone)]
pub(super) struct Symbol {
    pub kind: SymbolKind,
    /// Index of the first element among the scalars of its kind.
    pub offset: usize,
    /// `Some(n)` for a family `x[n]`.
    pub len: Option<usize>,
    pub span: Span,
}

/// The declared scalars of each kind, in declaration order (`x[3]` is three).
#[derive(Default)]
pub(super) struct Declared {
    pub states: Vec<String>,
    pub controls: Vec<String>,
    pub params: Vec<String>,
}

impl Declared {
    /// The names of one kind.
    pub fn of(&mut self, kind: SymbolKind) -> &mut Vec<String> {
        match kind {
            SymbolKind::State => &mut self.states,
            SymbolKind::Control => &mut self.controls,
            SymbolKind::Param => &mut self.params,
        }
    }

    pub fn nx(&self) -> usize {
        self.states.len()
    }

    pub fn nu(&self) -> usize {
        self.controls.len()
    }

    /// The graph variable of scalar `i` of `kind`: the states, then the
    /// controls, then the parameters.
    pub fn var_index(&self, kind: SymbolKind, i: usize) -> usize {
        match kind {
            SymbolKind::State => i,
            SymbolKind::Control => self.nx() + i,
            SymbolKind::Param => self.nx() + self.nu() + i,
        }
    }
}

/// Whether `name` is a function of the language.
pub(super) fn is_reserved(name: &str) -> bool {
    functions::find(name).is_some()
}

impl Lowerer {
    /// Checks that a new global name is not taken; reports and returns false if it is.
    pub(super) fn check_fresh(&mut self, name: &Ident) -> bool {
        let s = name.to_string();
        let prev = self
            .consts
            .get(&s)
            .map(|c| ("constant", c.1))
            .or_else(|| self.const_arrays.get(&s).map(|c| ("constant", c.1)))
            .or_else(|| self.symbols.get(&s).map(|sym| (sym.kind.noun(), sym.span)));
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

    /// `x` or `x[i]` naming one declared scalar: its kind and index in its vector.
    pub(super) fn symbol_ref(&mut self, e: &Expr) -> Option<(SymbolKind, usize)> {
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
    pub(super) fn element(&mut self, ident: &Ident, sym: &Symbol, index: Option<&Expr>) -> Option<usize> {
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

    pub(super) fn unknown_name(&mut self, ident: &Ident, expected: &str) {
        let s = ident.to_string();
        let mut candidates: Vec<String> = self.consts.keys().chain(self.const_arrays.keys()).chain(self.symbols.keys()).cloned().collect();
        for scope in &self.scopes {
            candidates.extend(scope.keys().cloned());
        }
        let best = candidates.iter().map(|c| (edit_distance(&s, c), c)).filter(|(d, _)| *d <= 2).min();
        let hint = match best {
            Some((_, c)) => format!("; did you mean `{c}`?"),
            None => String::new(),
        };
        self.errors.push(ident.span(), format!("unknown name `{s}`: expected {expected}{hint}"));
    }

    pub(super) fn lookup_local(&self, name: &str) -> Option<Id> {
        self.scopes.iter().rev().find_map(|s| s.get(name).copied())
    }

    pub(super) fn symbol_node(&mut self, span: Span, name: &str, sym: &Symbol, i: usize, ctx: Ctx) -> Option<Id> {
        match (ctx, sym.kind) {
            (Ctx::Const(what), _) => {
                self.errors.push(span, format!("{what} must be a compile-time constant, but `{name}` is a {}", sym.kind.noun()));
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
                self.errors.push(span, format!("control `{name}` cannot appear in `{block}`: the terminal stage has no control"));
                None
            }
            _ => Some(self.g.var(self.declared.var_index(sym.kind, sym.offset + i))),
        }
    }
}
