//! Tokens into the typed syntax tree of `ast`. Only the shape is checked here;
//! names, arities and constness are the business of `lower`.

use crate::ast::*;
use proc_macro2::{Delimiter, Spacing, TokenStream, TokenTree};
use syn::parse::{Parse, ParseStream};
use syn::spanned::Spanned;
use syn::{braced, parenthesized, Attribute, Expr, Ident, Token, Visibility};

const SECTIONS: &str = "`horizon`, `const`, `state`, `control`, `param`, `dynamics`, \
`stage_residual`, `terminal_residual`, `stage_cost`, `terminal_cost`, `bounds`, `path_constraints` or `terminal_constraints`";

/// Parses an `mhe!` declaration.
pub fn parse_mhe(input: ParseStream) -> syn::Result<Problem> {
    let mut p = parse_problem(input, Kind::Mhe)?;
    p.kind = Kind::Mhe;
    Ok(p)
}

impl Parse for Problem {
    fn parse(input: ParseStream) -> syn::Result<Self> {
        parse_problem(input, Kind::Ocp)
    }
}

fn parse_problem(input: ParseStream, kind: Kind) -> syn::Result<Problem> {
    {
        let mut attrs = input.call(Attribute::parse_outer)?;
        let runtime = runtime_path(&mut attrs)?;
        let vis: Visibility = input.parse()?;
        if !input.peek(Token![struct]) {
            return Err(input.error("expected `struct Name;` first: the name of the generated problem type, e.g. `pub struct Unicycle;`"));
        }
        input.parse::<Token![struct]>()?;
        let name: Ident = input.parse()?;
        input.parse::<Token![;]>()?;
        let mut items = Vec::new();
        while !input.is_empty() {
            items.push(parse_item(input, kind)?);
        }
        Ok(Problem { kind, attrs, runtime, vis, name, items })
    }
}

/// Takes `#[ocp(crate = "path")]` out of `attrs` (serde's convention for a
/// renamed dependency): the path the emitted code names the runtime by.
/// Without it, `::ocp_runtime`.
fn runtime_path(attrs: &mut Vec<Attribute>) -> syn::Result<syn::Path> {
    let mut path: syn::Path = syn::parse_quote!(::ocp_runtime);
    let mut kept = Vec::with_capacity(attrs.len());
    for attr in attrs.drain(..) {
        if !attr.path().is_ident("ocp") {
            kept.push(attr);
            continue;
        }
        attr.parse_nested_meta(|meta| {
            if meta.path.is_ident("crate") {
                let s: syn::LitStr = meta.value()?.parse()?;
                path = s.parse()?;
                Ok(())
            } else {
                Err(meta.error("unknown `ocp` option: the only one is `crate = \"path::to::ocp_runtime\"`"))
            }
        })?;
    }
    *attrs = kept;
    Ok(path)
}

fn parse_item(input: ParseStream, kind: Kind) -> syn::Result<Item> {
    if input.peek(Token![const]) {
        input.parse::<Token![const]>()?;
        let mut decls = Vec::new();
        loop {
            let name: Ident = input.parse()?;
            input.parse::<Token![=]>()?;
            let value = parse_expr_until(input, &[",", ";"])?;
            decls.push(ConstDecl { name, value });
            if input.peek(Token![,]) {
                input.parse::<Token![,]>()?;
                continue;
            }
            input.parse::<Token![;]>()?;
            break;
        }
        return Ok(Item::Const(decls));
    }
    let keyword: Ident = input.parse().map_err(|e| syn::Error::new(e.span(), format!("expected a section: {SECTIONS}")))?;
    let kw = keyword.to_string();
    // Words of the other macro: say which to use instead.
    let wrong = match (kind, kw.as_str()) {
        (Kind::Mhe, "horizon") => Some("`mhe!` calls the horizon `window = N_E;`"),
        (Kind::Mhe, "control" | "controls") => Some("`mhe!` estimates inputs: declare them with `input`"),
        (Kind::Mhe, "stage_residual" | "terminal_residual" | "stage_cost" | "terminal_cost") => {
            Some("`mhe!` builds its residuals from `measurement { .. }` and the inputs; remove this block")
        }
        (Kind::Ocp, "window") => Some("`window` belongs to `mhe!`; `ocp!` takes `horizon = N;`"),
        (Kind::Ocp, "input" | "inputs" | "measurement") => Some("this section belongs to `mhe!`"),
        _ => None,
    };
    if let Some(msg) = wrong {
        return Err(syn::Error::new(keyword.span(), msg));
    }
    let symbol_kind = match kw.as_str() {
        "state" | "states" => Some(SymbolKind::State),
        "control" | "controls" | "input" | "inputs" => Some(SymbolKind::Control),
        "param" | "params" => Some(SymbolKind::Param),
        _ => None,
    };
    if let Some(kind) = symbol_kind {
        let mut decls = Vec::new();
        loop {
            let name: Ident = input.parse()?;
            let len = if input.peek(syn::token::Bracket) {
                let content;
                syn::bracketed!(content in input);
                Some(content.parse::<Expr>()?)
            } else {
                None
            };
            decls.push(SymbolDecl { name, len });
            if input.peek(Token![,]) {
                input.parse::<Token![,]>()?;
                continue;
            }
            input.parse::<Token![;]>()?;
            break;
        }
        return Ok(Item::Symbols { kind, decls });
    }
    let block_kind = match kw.as_str() {
        "stage_residual" => Some(BlockKind::StageResidual),
        "terminal_residual" => Some(BlockKind::TerminalResidual),
        "stage_cost" => Some(BlockKind::StageCost),
        "terminal_cost" => Some(BlockKind::TerminalCost),
        "bounds" => Some(BlockKind::Bounds),
        "path_constraints" => Some(BlockKind::PathConstraints),
        "measurement" => Some(BlockKind::Measurement),
        "terminal_constraints" => Some(BlockKind::TerminalConstraints),
        _ => None,
    };
    if let Some(kind) = block_kind {
        let mut options = Vec::new();
        if input.peek(syn::token::Paren) {
            let content;
            parenthesized!(content in input);
            let list = content.parse_terminated(Ident::parse, Token![,])?;
            options.extend(list);
        }
        let body = parse_block(input)?;
        return Ok(Item::Block { kind, keyword, options, body });
    }
    match kw.as_str() {
        "horizon" | "window" => {
            input.parse::<Token![=]>()?;
            let value = parse_expr_until(input, &[";"])?;
            input.parse::<Token![;]>()?;
            Ok(Item::Horizon { keyword, value })
        }
        "dynamics" => parse_dynamics(input, keyword).map(Item::Dynamics),
        _ => Err(syn::Error::new(keyword.span(), format!("unknown section `{kw}`; expected {SECTIONS}"))),
    }
}

fn parse_dynamics(input: ParseStream, keyword: Ident) -> syn::Result<Dynamics> {
    let kind_ident: Ident =
        input.parse().map_err(|e| syn::Error::new(e.span(), "expected `ode(euler | rk4, dt = ..)` or `discrete` after `dynamics`"))?;
    let mut dt = None;
    let mut integrator = None;
    let mut steps = None;
    let is_ode = match kind_ident.to_string().as_str() {
        "ode" => true,
        "discrete" => false,
        other => {
            return Err(syn::Error::new(kind_ident.span(), format!("unknown dynamics kind `{other}`; expected `ode(..)` or `discrete`")))
        }
    };
    if input.peek(syn::token::Paren) {
        let content;
        parenthesized!(content in input);
        while !content.is_empty() {
            let key: Ident = content.parse()?;
            let key_s = key.to_string();
            if content.peek(Token![=]) {
                content.parse::<Token![=]>()?;
                let value = parse_expr_until(&content, &[","])?;
                match key_s.as_str() {
                    "dt" => dt = Some(value),
                    "steps" if is_ode => steps = Some(value),
                    _ => {
                        return Err(syn::Error::new(
                            key.span(),
                            format!("unknown option `{key_s}`; expected `dt = ..`{}", if is_ode { " or `steps = ..`" } else { "" }),
                        ))
                    }
                }
            } else {
                match key_s.as_str() {
                    "euler" if is_ode => integrator = Some(Integrator::Euler),
                    "rk4" if is_ode => integrator = Some(Integrator::Rk4),
                    _ => {
                        return Err(syn::Error::new(
                            key.span(),
                            format!(
                                "unknown integrator `{key_s}`; expected `euler` or `rk4`{}",
                                if is_ode { "" } else { " (and only with `ode`)" }
                            ),
                        ))
                    }
                }
            }
            if content.peek(Token![,]) {
                content.parse::<Token![,]>()?;
            }
        }
    }
    let kind = if is_ode {
        let Some(integrator) = integrator else {
            return Err(syn::Error::new(
                kind_ident.span(),
                "an `ode` needs an integrator: `ode(euler, dt = ..)` or `ode(rk4, dt = .., steps = ..)`",
            ));
        };
        if dt.is_none() {
            return Err(syn::Error::new(kind_ident.span(), "an `ode` needs its sample time: `dt = ..`"));
        }
        DynamicsKind::Ode { integrator, steps }
    } else {
        DynamicsKind::Discrete
    };
    let body = parse_block(input)?;
    Ok(Dynamics { keyword, kind, dt, body })
}

fn parse_block(input: ParseStream) -> syn::Result<Vec<Stmt>> {
    let content;
    braced!(content in input);
    let mut stmts = Vec::new();
    while !content.is_empty() {
        stmts.push(parse_stmt(&content)?);
    }
    Ok(stmts)
}

fn parse_stmt(input: ParseStream) -> syn::Result<Stmt> {
    if input.peek(Token![let]) {
        input.parse::<Token![let]>()?;
        let name: Ident = input.parse()?;
        input.parse::<Token![=]>()?;
        let value = parse_expr_until(input, &[";"])?;
        input.parse::<Token![;]>()?;
        return Ok(Stmt::Let { name, value });
    }
    if input.peek(Token![for]) {
        let for_tok = input.parse::<Token![for]>()?;
        let var: Ident = input.parse()?;
        input.parse::<Token![in]>()?;
        let range = Expr::parse_without_eager_brace(input)?;
        let Expr::Range(range) = range else {
            return Err(syn::Error::new(range.span(), "expected a range `a..b` or `a..=b`"));
        };
        let (Some(start), Some(end)) = (range.start, range.end) else {
            return Err(syn::Error::new(range.limits.span(), "a loop range needs both ends: `a..b`"));
        };
        let inclusive = matches!(range.limits, syn::RangeLimits::Closed(_));
        let body = parse_block(input)?;
        return Ok(Stmt::For { var, start: *start, end: *end, inclusive, body, span: for_tok.span });
    }
    let fork = input.fork();
    if let Ok(op) = fork.parse::<Ident>() {
        let op_s = op.to_string();
        if (op_s == "der" || op_s == "next") && fork.peek(syn::token::Paren) && fork.peek2(Token![=]) {
            input.parse::<Ident>()?;
            let content;
            parenthesized!(content in input);
            let target: Expr = content.parse()?;
            input.parse::<Token![=]>()?;
            let value = parse_expr_until(input, &[";"])?;
            input.parse::<Token![;]>()?;
            return Ok(Stmt::Equation { op, target, value });
        }
        if op_s == "huber" && fork.peek(syn::token::Paren) {
            input.parse::<Ident>()?;
            let content;
            parenthesized!(content in input);
            let threshold: Expr = content.parse()?;
            if !content.is_empty() {
                return Err(content.error("expected `huber(k)` with one threshold"));
            }
            // The rest is a row, possibly `angle ..`.
            return match parse_stmt(input)? {
                Stmt::Row { row, soft: None, angle, huber: None, span } => {
                    Ok(Stmt::Row { row, soft: None, angle, huber: Some(Huber { keyword: op, threshold }), span })
                }
                _ => Err(syn::Error::new(op.span(), "`huber(k)` goes before a measurement row: `huber(0.1) r;`")),
            };
        }
        if op_s == "soft" && fork.peek(syn::token::Paren) {
            input.parse::<Ident>()?;
            let soft = parse_soft(input, op)?;
            let (row, span) = parse_row(input)?;
            return Ok(Stmt::Row { row, soft: Some(soft), angle: None, huber: None, span });
        }
        // `angle expr;`: an identifier followed by more than `;` or an operator.
        if op_s == "angle"
            && !fork.peek(Token![;])
            && !fork.peek(syn::token::Paren)
            && !fork.peek(syn::token::Bracket)
            && !fork.peek(Token![+])
            && !fork.peek(Token![-])
            && !fork.peek(Token![*])
            && !fork.peek(Token![/])
            && !fork.peek(Token![.])
            && !fork.peek(Token![<])
            && !fork.peek(Token![>])
            && !fork.peek(Token![=])
        {
            input.parse::<Ident>()?;
            let (row, span) = parse_row(input)?;
            return Ok(Stmt::Row { row, soft: None, angle: Some(op), huber: None, span });
        }
    }
    let (row, span) = parse_row(input)?;
    Ok(Stmt::Row { row, soft: None, angle: None, huber: None, span })
}

fn parse_soft(input: ParseStream, keyword: Ident) -> syn::Result<Soft> {
    let content;
    parenthesized!(content in input);
    let mut soft = Soft { keyword, l1: None, l2: None };
    while !content.is_empty() {
        let key: Ident = content.parse()?;
        content.parse::<Token![=]>()?;
        let value = parse_expr_until(&content, &[","])?;
        match key.to_string().as_str() {
            "l1" => soft.l1 = Some(value),
            "l2" => soft.l2 = Some(value),
            other => {
                return Err(syn::Error::new(
                    key.span(),
                    format!("unknown penalty `{other}`; expected `l1 = ..` (exact penalty) or `l2 = ..` (quadratic)"),
                ))
            }
        }
        if content.peek(Token![,]) {
            content.parse::<Token![,]>()?;
        }
    }
    if soft.l1.is_none() && soft.l2.is_none() {
        return Err(syn::Error::new(soft.keyword.span(), "`soft(..)` needs a penalty: `soft(l1 = 1e3)`, `soft(l2 = 10)` or both"));
    }
    Ok(soft)
}

/// Collects the tokens of one row up to its `;` and splits them at the
/// top-level comparisons `<=`, `>=` and `==` (a chain such as `lo <= g <= hi`
/// is not a Rust expression, so syn cannot parse it whole). Comparisons inside
/// an `if` condition are left alone.
fn parse_row(input: ParseStream) -> syn::Result<(Row, proc_macro2::Span)> {
    let span = input.span();
    let mut parts: Vec<TokenStream> = vec![TokenStream::new()];
    let mut ops = Vec::new();
    let mut in_if_condition = false;
    let mut pending: Option<proc_macro2::Punct> = None;
    loop {
        if input.is_empty() {
            return Err(input.error("expected `;` at the end of the row"));
        }
        if input.peek(Token![;]) && pending.is_none() {
            input.parse::<Token![;]>()?;
            break;
        }
        let tt: TokenTree = input.parse()?;
        let current = parts.last_mut().unwrap();
        if let Some(first) = pending.take() {
            if let TokenTree::Punct(p) = &tt {
                if p.as_char() == '=' {
                    let op = match first.as_char() {
                        '<' => RowOp::Le,
                        '>' => RowOp::Ge,
                        _ => RowOp::Eq,
                    };
                    ops.push(op);
                    parts.push(TokenStream::new());
                    continue;
                }
            }
            current.extend([TokenTree::Punct(first)]);
            let current = parts.last_mut().unwrap();
            current.extend([tt]);
            continue;
        }
        match &tt {
            TokenTree::Ident(i) if i == "if" => in_if_condition = true,
            TokenTree::Group(g) if g.delimiter() == Delimiter::Brace => in_if_condition = false,
            TokenTree::Punct(p)
                if !in_if_condition
                    && matches!(p.as_char(), '<' | '>' | '=')
                    && p.spacing() == Spacing::Joint
                    && input.peek(Token![=])
                    && !input.peek(Token![==]) =>
            {
                pending = Some(p.clone());
                continue;
            }
            _ => {}
        }
        current.extend([tt]);
    }
    let mut exprs = Vec::new();
    for p in parts {
        if p.is_empty() {
            return Err(syn::Error::new(span, "expected an expression on each side of the comparison"));
        }
        exprs.push(syn::parse2::<Expr>(p)?);
    }
    Ok((Row { parts: exprs, ops }, span))
}

/// Parses an expression that ends at one of `stops` (not consumed) or at the
/// end of the stream.
fn parse_expr_until(input: ParseStream, stops: &[&str]) -> syn::Result<Expr> {
    let mut tokens = TokenStream::new();
    let span = input.span();
    while !input.is_empty() {
        let at_stop = stops.iter().any(|s| match *s {
            ";" => input.peek(Token![;]),
            "," => input.peek(Token![,]),
            _ => false,
        });
        if at_stop {
            break;
        }
        let tt: TokenTree = input.parse()?;
        tokens.extend([tt]);
    }
    if tokens.is_empty() {
        return Err(syn::Error::new(span, "expected an expression"));
    }
    syn::parse2::<Expr>(tokens)
}
