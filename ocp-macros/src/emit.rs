//! A lowered [`Model`] into Rust: a unit type implementing
//! `ocp_runtime::OcpModel`, each function straight-line code over
//! fixed-size arrays (so no index can panic), one `let` per shared node,
//! and a long function in parts of bounded length ([`PART_LEN`]).

use crate::ast::Problem;
use crate::lower::{Constraint, Function, Model};
use crate::sym::{Cmp, Graph, Id, Node, Op1, Op2};
use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};
use std::collections::{HashMap, HashSet};

/// Which argument slice a variable index lives in: `x`, `u`, `p`, then
/// the Lagrangian's multipliers `lam`.
struct Layout {
    nx: usize,
    nu: usize,
    np: usize,
}

/// One output argument: its name and the `(index, node)` pairs written.
struct Output {
    name: &'static str,
    len: usize,
    writes: Vec<(usize, Id)>,
}

fn float(v: f64) -> TokenStream {
    if v.is_nan() {
        quote!(f64::NAN)
    } else if v == f64::INFINITY {
        quote!(f64::INFINITY)
    } else if v == f64::NEG_INFINITY {
        quote!(f64::NEG_INFINITY)
    } else if v < 0.0 {
        let l = Literal::f64_suffixed(-v);
        quote!((-#l))
    } else {
        let l = Literal::f64_suffixed(v);
        quote!(#l)
    }
}

fn operand(g: &Graph, lay: &Layout, id: Id) -> TokenStream {
    match g.node(id) {
        Node::Const(bits) => float(f64::from_bits(bits)),
        Node::Var(v) => {
            let v = v as usize;
            if v < lay.nx {
                quote!(x[#v])
            } else if v < lay.nx + lay.nu {
                let i = v - lay.nx;
                quote!(u[#i])
            } else if v < lay.nx + lay.nu + lay.np {
                let i = v - lay.nx - lay.nu;
                quote!(p[#i])
            } else {
                let i = v - lay.nx - lay.nu - lay.np;
                quote!(lam[#i])
            }
        }
        _ => {
            let t = temp(id);
            quote!(#t)
        }
    }
}

fn node_expr(g: &Graph, lay: &Layout, id: Id) -> TokenStream {
    let o = |c: Id| operand(g, lay, c);
    match g.node(id) {
        Node::Const(_) | Node::Var(_) => o(id),
        Node::Unary(op, a) => {
            let a = o(a);
            match op {
                Op1::Neg => quote!(-#a),
                // Every other operation is the `f64` method of its name.
                _ => {
                    let method = proc_macro2::Ident::new(op.name(), proc_macro2::Span::call_site());
                    quote!(#a.#method())
                }
            }
        }
        Node::Binary(op, a, b) => {
            let (a, b) = (o(a), o(b));
            match op {
                Op2::Add => quote!(#a + #b),
                Op2::Sub => quote!(#a - #b),
                Op2::Mul => quote!(#a * #b),
                Op2::Div => quote!(#a / #b),
                Op2::Pow => quote!(#a.powf(#b)),
                Op2::Atan2 => quote!(#a.atan2(#b)),
            }
        }
        Node::Powi(a, n) => {
            let a = o(a);
            match n {
                2 => quote!(#a * #a),
                3 => quote!(#a * #a * #a),
                -1 => quote!(1.0f64 / #a),
                _ => quote!(#a.powi(#n)),
            }
        }
        Node::Select(c, a, b, t, e) => {
            let (a, b, t, e) = (o(a), o(b), o(t), o(e));
            let cmp = match c {
                Cmp::Lt => quote!(<),
                Cmp::Le => quote!(<=),
                Cmp::Gt => quote!(>),
                Cmp::Ge => quote!(>=),
            };
            quote!(if #a #cmp #b { #t } else { #e })
        }
    }
}

/// Statements in one emitted function at most. LLVM's register allocator
/// takes time superlinear in a function's length, so one long
/// straight-line Jacobian would dominate a release build. Longer bodies
/// are split into functions of this many statements, each returning the
/// values later ones read in an array on the stack.
pub(crate) const PART_LEN: usize = 1000;

/// `let` statements in groups: every `let` opens a scope that nests until
/// the block ends, and rustc's debug information recurses once per
/// level, so thousands of them in a row overflow its stack. In groups,
/// each computed in a block and bound by one tuple pattern, the nesting is
/// the number of groups plus a group's size, about twice the root of the
/// count.
fn grouped_lets(lets: &[(proc_macro2::Ident, TokenStream)]) -> TokenStream {
    let group = ((lets.len() as f64).sqrt().ceil() as usize).max(32);
    let mut stmts = TokenStream::new();
    for chunk in lets.chunks(group) {
        let names: Vec<_> = chunk.iter().map(|(t, _)| t).collect();
        let defs = chunk.iter().map(|(t, e)| quote!(let #t: f64 = #e;));
        stmts.extend(quote!(let (#(#names,)*) = { #(#defs)* (#(#names,)*) };));
    }
    stmts
}

fn temp(id: Id) -> proc_macro2::Ident {
    format_ident!("t{}", id)
}

/// The statements that compute `outputs` from `inputs` and write them.
fn body(g: &Graph, lay: &Layout, inputs: &[Arg], outputs: &[Output]) -> TokenStream {
    let roots: Vec<Id> = outputs.iter().flat_map(|o| o.writes.iter().map(|w| w.1)).collect();
    let order: Vec<Id> = g.topo_order(&roots).into_iter().filter(|&id| !g.is_leaf(id)).collect();
    let mut stmts = TokenStream::new();
    if order.len() <= PART_LEN {
        let lets: Vec<_> = order.iter().map(|&id| (temp(id), node_expr(g, lay, id))).collect();
        stmts.extend(grouped_lets(&lets));
        for out in outputs {
            let name = format_ident!("{}", out.name);
            for &(i, id) in &out.writes {
                let v = operand(g, lay, id);
                stmts.extend(quote!(#name[#i] = #v;));
            }
        }
        return stmts;
    }
    split_body(g, lay, inputs, outputs, &order)
}

/// [`body`] for more than [`PART_LEN`] statements: `order` (the nodes
/// computed, children first) in parts of that many.
fn split_body(g: &Graph, lay: &Layout, inputs: &[Arg], outputs: &[Output], order: &[Id]) -> TokenStream {
    let mut stmts = TokenStream::new();
    // Each node's part. A node read by a later part is exported: returned
    // in its part's array, at `export[node]`. A part writes the outputs it
    // computes itself.
    let part_of: HashMap<Id, usize> = order.iter().enumerate().map(|(i, &id)| (id, i / PART_LEN)).collect();
    let chunks: Vec<&[Id]> = order.chunks(PART_LEN).collect();
    let mut imports: Vec<Vec<Id>> = Vec::new();
    let mut exported: HashSet<Id> = HashSet::new();
    for (k, chunk) in chunks.iter().enumerate() {
        let (mut read, mut seen) = (Vec::new(), HashSet::new());
        for &id in chunk.iter() {
            for c in g.children(id) {
                if part_of.get(&c).is_some_and(|&pc| pc < k) && seen.insert(c) {
                    read.push(c);
                }
            }
        }
        exported.extend(read.iter().copied());
        imports.push(read);
    }
    let exports: Vec<Vec<Id>> = chunks.iter().map(|c| c.iter().copied().filter(|id| exported.contains(id)).collect()).collect();
    let export: HashMap<Id, usize> = exports.iter().flat_map(|e| e.iter().enumerate().map(|(i, &id)| (id, i))).collect();
    let array = |k: usize| format_ident!("__e{}", k);
    let params: Vec<TokenStream> = inputs
        .iter()
        .map(|a| {
            let (n, len) = (format_ident!("{}", a.name), a.len);
            quote!(#n: &[f64; #len])
        })
        .collect();
    let args: Vec<_> = inputs.iter().map(|a| format_ident!("{}", a.name)).collect();
    for (k, chunk) in chunks.iter().enumerate() {
        // The earlier parts this one reads from, each array by reference,
        // and the outputs it writes.
        let mut sources: Vec<usize> = imports[k].iter().map(|c| part_of[c]).collect();
        sources.sort_unstable();
        sources.dedup();
        let mut in_params: Vec<TokenStream> = sources
            .iter()
            .map(|&j| {
                let (e, len) = (array(j), exports[j].len());
                quote!(#e: &[f64; #len])
            })
            .collect();
        let mut in_args: Vec<TokenStream> = sources
            .iter()
            .map(|&j| {
                let e = array(j);
                quote!(&#e)
            })
            .collect();
        let mut writes = TokenStream::new();
        for out in outputs {
            let mine: Vec<_> = out.writes.iter().filter(|w| part_of.get(&w.1) == Some(&k)).collect();
            if mine.is_empty() {
                continue;
            }
            let (name, len) = (format_ident!("{}", out.name), out.len);
            in_params.push(quote!(#name: &mut [f64; #len]));
            in_args.push(quote!(#name));
            for &&(i, id) in &mine {
                let t = temp(id);
                writes.extend(quote!(#name[#i] = #t;));
            }
        }
        let mut lets: Vec<_> = imports[k]
            .iter()
            .map(|&c| {
                let (e, i) = (array(part_of[&c]), export[&c]);
                (temp(c), quote!(#e[#i]))
            })
            .collect();
        lets.extend(chunk.iter().map(|&id| (temp(id), node_expr(g, lay, id))));
        let code = grouped_lets(&lets);
        let (out, len) = (array(k), exports[k].len());
        let values = exports[k].iter().map(|&id| temp(id));
        let part = format_ident!("__part{}", k);
        stmts.extend(quote! {
            #[inline(never)]
            fn #part(#(#params,)* #(#in_params),*) -> [f64; #len] {
                #code
                #writes
                [#(#values),*]
            }
            let #out = #part(#(#args,)* #(#in_args),*);
        });
    }
    // The outputs that are an input or a constant.
    for out in outputs {
        let name = format_ident!("{}", out.name);
        for &(i, id) in out.writes.iter().filter(|w| g.is_leaf(w.1)) {
            let v = operand(g, lay, id);
            stmts.extend(quote!(#name[#i] = #v;));
        }
    }
    stmts
}

fn values(name: &'static str, f: &Function) -> Output {
    Output { name, len: f.values.len(), writes: f.values.iter().copied().enumerate().collect() }
}

/// Column-major nonzeros of a row-major Jacobian of nodes.
fn jac(name: &'static str, rows: &[Vec<Id>], cols: usize) -> Output {
    let m = rows.len();
    let mut writes = Vec::new();
    for j in 0..cols {
        for (i, row) in rows.iter().enumerate() {
            if row[j] != Graph::ZERO {
                writes.push((i + j * m, row[j]));
            }
        }
    }
    Output { name, len: m * cols, writes }
}

/// Column-major nonzeros of a symmetric matrix given by its lower
/// triangle (`rows[i][j]`, `j <= i`), both triangles written.
#[allow(clippy::needless_range_loop, reason = "the loop reads both triangles, `lower[i][j]` and `lower[j][i]`")]
fn symmetric(name: &'static str, lower: &[Vec<Id>]) -> Output {
    let n = lower.len();
    let mut writes = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let id = if j <= i { lower[i][j] } else { lower[j][i] };
            if id != Graph::ZERO {
                writes.push((i + j * n, id));
            }
        }
    }
    Output { name, len: n * n, writes }
}

fn nz_indices(o: &Output) -> TokenStream {
    let idx = o.writes.iter().map(|w| w.0);
    quote!(&[#(#idx),*])
}

struct Arg {
    name: &'static str,
    len: usize,
}

/// A whole trait method: size checks, then the body.
fn method(g: &Graph, lay: &Layout, fn_name: &str, inputs: &[Arg], outputs: &[Output], stats: &mut Vec<TokenStream>) -> TokenStream {
    let fname = format_ident!("{}", fn_name);
    let mut params = Vec::new();
    let mut checks = Vec::new();
    for a in inputs {
        let n = format_ident!("{}", a.name);
        let len = a.len;
        let s = a.name;
        params.push(quote!(#n: &[f64]));
        checks.push(quote!(let #n: &[f64; #len] = __ocp_rt::model::fixed(#n, #s)?;));
    }
    for o in outputs {
        let n = format_ident!("{}", o.name);
        let len = o.len;
        let s = o.name;
        params.push(quote!(#n: &mut [f64]));
        checks.push(quote!(let #n: &mut [f64; #len] = __ocp_rt::model::fixed_mut(#n, #s)?;));
    }
    let code = body(g, lay, inputs, outputs);
    let roots: Vec<Id> = outputs.iter().flat_map(|o| o.writes.iter().map(|w| w.1)).collect();
    let ops = g.dag_ops(&roots);
    let tree = g.tree_ops(&roots);
    let nonzeros = roots.len();
    let entries: usize = outputs.iter().map(|o| o.len).sum();
    stats.push(quote!(__ocp_rt::CodegenStats {
        function: #fn_name, ops: #ops, tree_ops: #tree, nonzeros: #nonzeros, entries: #entries
    }));
    quote! {
        #[inline]
        fn #fname(#(#params),*) -> ::core::result::Result<(), __ocp_rt::ModelError> {
            #(#checks)*
            #code
            Ok(())
        }
    }
}

fn floats(v: impl IntoIterator<Item = f64>) -> TokenStream {
    let items = v.into_iter().map(float);
    quote!(&[#(#items),*])
}

fn soft(cs: &[Constraint]) -> TokenStream {
    let items = cs.iter().map(|c| match c.soft {
        None => quote!(None),
        Some((l1, l2)) => {
            let (l1, l2) = (float(l1), float(l2));
            quote!(Some(__ocp_rt::SoftPenalty { l1: #l1, l2: #l2 }))
        }
    });
    quote!(&[#(#items),*])
}

fn strs(v: &[String]) -> TokenStream {
    quote!(&[#(#v),*])
}

pub fn emit(problem: &Problem, m: &Model) -> TokenStream {
    let g = &m.graph;
    let (nx, nu, np) = (m.nx(), m.nu(), m.np());
    let lay = Layout { nx, nu, np };
    let (ny, nyn, ng, ngn) = (m.stage_residual.values.len(), m.terminal_residual.values.len(), m.path.len(), m.terminal.len());
    let x = || Arg { name: "x", len: nx };
    let u = || Arg { name: "u", len: nu };
    let p = || Arg { name: "p", len: np };
    let mut stats = Vec::new();

    let dyn_jx = jac("jac_x", &m.dynamics.jac_x, nx);
    let dyn_ju = jac("jac_u", &m.dynamics.jac_u, nu);
    let st_jx = jac("jac_x", &m.stage_residual.jac_x, nx);
    let st_ju = jac("jac_u", &m.stage_residual.jac_u, nu);
    let te_jx = jac("jac_x", &m.terminal_residual.jac_x, nx);
    let pc_jx = jac("jac_x", &m.path_fn.jac_x, nx);
    let pc_ju = jac("jac_u", &m.path_fn.jac_u, nu);
    let tc_jx = jac("jac_x", &m.terminal_fn.jac_x, nx);
    let nz = [&dyn_jx, &dyn_ju, &st_jx, &st_ju, &te_jx, &pc_jx, &pc_ju, &tc_jx].map(nz_indices);
    let (stage_multipliers, terminal_multipliers) = (ny + 1 + nx + ng, nyn + 1 + ngn);
    let exact = m.hessians.is_some();
    let stage_h = symmetric("hess", m.hessians.as_ref().map_or(&[], |h| &h.stage[..]));
    let terminal_h = symmetric("hess", m.hessians.as_ref().map_or(&[], |h| &h.terminal[..]));
    let (stage_h_nz, terminal_h_nz) = (nz_indices(&stage_h), nz_indices(&terminal_h));
    let lam = |len: usize| Arg { name: "lam", len };
    let [dyn_jx_nz, dyn_ju_nz, st_jx_nz, st_ju_nz, te_jx_nz, pc_jx_nz, pc_ju_nz, tc_jx_nz] = nz;
    // A Jacobian whose every entry folded to a constant: the runtime takes
    // such a row's coefficients once.
    let constant_rows = |jx: &[Vec<Id>], ju: &[Vec<Id>], rows: usize| -> Vec<bool> {
        let entries = |i: usize| jx[i].iter().chain(ju.get(i).into_iter().flatten());
        (0..rows).map(|i| entries(i).all(|&d| g.as_const(d).is_some())).collect()
    };
    let path_constant = constant_rows(&m.path_fn.jac_x, &m.path_fn.jac_u, ng);
    let terminal_constant = constant_rows(&m.terminal_fn.jac_x, &[], ngn);
    let path_uses_u: Vec<bool> = (0..ng).map(|i| m.path_fn.jac_u[i].iter().any(|&d| d != Graph::ZERO)).collect();

    let methods = [
        method(g, &lay, "dynamics", &[x(), u(), p()], &[values("x_next", &m.dynamics)], &mut stats),
        method(g, &lay, "dynamics_jac", &[x(), u(), p()], &[values("x_next", &m.dynamics), dyn_jx, dyn_ju], &mut stats),
        method(g, &lay, "stage_residual", &[x(), u(), p()], &[values("r", &m.stage_residual)], &mut stats),
        method(g, &lay, "stage_residual_jac", &[x(), u(), p()], &[values("r", &m.stage_residual), st_jx, st_ju], &mut stats),
        method(g, &lay, "terminal_residual", &[x(), p()], &[values("r", &m.terminal_residual)], &mut stats),
        method(g, &lay, "terminal_residual_jac", &[x(), p()], &[values("r", &m.terminal_residual), te_jx], &mut stats),
        method(g, &lay, "path_constraints", &[x(), u(), p()], &[values("g", &m.path_fn)], &mut stats),
        method(g, &lay, "path_constraints_jac", &[x(), u(), p()], &[values("g", &m.path_fn), pc_jx, pc_ju], &mut stats),
        method(g, &lay, "terminal_constraints", &[x(), p()], &[values("g", &m.terminal_fn)], &mut stats),
        method(g, &lay, "terminal_constraints_jac", &[x(), p()], &[values("g", &m.terminal_fn), tc_jx], &mut stats),
        method(g, &lay, "stage_cost", &[x(), u(), p()], &[values("value", &m.stage_cost)], &mut stats),
        method(
            g,
            &lay,
            "stage_cost_grad",
            &[x(), u(), p()],
            &[values("value", &m.stage_cost), jac("grad_x", &m.stage_cost.jac_x, nx), jac("grad_u", &m.stage_cost.jac_u, nu)],
            &mut stats,
        ),
        method(g, &lay, "terminal_cost", &[x(), p()], &[values("value", &m.terminal_cost)], &mut stats),
        method(
            g,
            &lay,
            "terminal_cost_grad",
            &[x(), p()],
            &[values("value", &m.terminal_cost), jac("grad_x", &m.terminal_cost.jac_x, nx)],
            &mut stats,
        ),
    ];
    let hessians = if exact {
        let stage = method(g, &lay, "stage_hessian", &[x(), u(), p(), lam(stage_multipliers)], &[stage_h], &mut stats);
        let terminal = method(g, &lay, "terminal_hessian", &[x(), p(), lam(terminal_multipliers)], &[terminal_h], &mut stats);
        quote!(#stage #terminal)
    } else {
        quote! {
            fn stage_hessian(x: &[f64], u: &[f64], p: &[f64], lam: &[f64], hess: &mut [f64]) -> ::core::result::Result<(), __ocp_rt::ModelError> {
                Err(__ocp_rt::ModelError::NoHessian)
            }
            fn terminal_hessian(x: &[f64], p: &[f64], lam: &[f64], hess: &mut [f64]) -> ::core::result::Result<(), __ocp_rt::ModelError> {
                Err(__ocp_rt::ModelError::NoHessian)
            }
        }
    };
    let (has_stage_cost, has_terminal_cost) = (m.has_stage_cost, m.has_terminal_cost);
    let ode = match &m.ode {
        Some(f) => {
            let out = Output { name: "xdot", len: nx, writes: f.iter().copied().enumerate().collect() };
            method(g, &lay, "ode", &[x(), u(), p()], &[out], &mut stats)
        }
        None => quote! {
            fn ode(x: &[f64], u: &[f64], p: &[f64], xdot: &mut [f64]) -> ::core::result::Result<(), __ocp_rt::ModelError> {
                Err(__ocp_rt::ModelError::NoOde)
            }
        },
    };

    let Problem { attrs, runtime, vis, name, .. } = problem;
    let name_str = name.to_string();
    let horizon = m.horizon;
    let dt = match m.dt {
        Some(v) => {
            let v = float(v);
            quote!(Some(#v))
        }
        None => quote!(None),
    };
    let (state_names, control_names, param_names) = (strs(&m.state_names), strs(&m.control_names), strs(&m.param_names));
    let x_lo = floats(m.x_bounds.iter().map(|b| b.0));
    let x_hi = floats(m.x_bounds.iter().map(|b| b.1));
    let u_lo = floats(m.u_bounds.iter().map(|b| b.0));
    let u_hi = floats(m.u_bounds.iter().map(|b| b.1));
    let pc_lo = floats(m.path.iter().map(|c| c.lo));
    let pc_hi = floats(m.path.iter().map(|c| c.hi));
    let tc_lo = floats(m.terminal.iter().map(|c| c.lo));
    let tc_hi = floats(m.terminal.iter().map(|c| c.hi));
    let pc_soft = soft(&m.path);
    let (stage_angles, terminal_angles, nmeas) = (&m.stage_angles, &m.terminal_angles, m.nmeas);
    let tc_soft = soft(&m.terminal);
    let meas_huber = floats(m.measurement_huber.iter().copied());

    quote! {
        #(#attrs)*
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
        #vis struct #name;

        // The runtime under one private name, inside an anonymous const so
        // that two declarations in one module do not clash: the emitted
        // code then follows a renamed dependency (`#[ocp(crate = "..")]`).
        const _: () = {
        use #runtime as __ocp_rt;
        // The float methods `core` lacks, for a `no_std` build; with `std`
        // the inherent methods come first and this goes unused.
        #[allow(unused_imports)]
        use __ocp_rt::__private::Float as _;
        #[allow(unused_variables, clippy::all)]
        impl __ocp_rt::OcpModel for #name {
            const NAME: &'static str = #name_str;
            const NX: usize = #nx;
            const NU: usize = #nu;
            const NP: usize = #np;
            const NY: usize = #ny;
            const NYN: usize = #nyn;
            const NG: usize = #ng;
            const NGN: usize = #ngn;
            const HORIZON: usize = #horizon;
            const DT: Option<f64> = #dt;
            const STATE_NAMES: &'static [&'static str] = #state_names;
            const CONTROL_NAMES: &'static [&'static str] = #control_names;
            const PARAM_NAMES: &'static [&'static str] = #param_names;
            const STATE_LOWER: &'static [f64] = #x_lo;
            const STATE_UPPER: &'static [f64] = #x_hi;
            const CONTROL_LOWER: &'static [f64] = #u_lo;
            const CONTROL_UPPER: &'static [f64] = #u_hi;
            const STAGE_RESIDUAL_ANGLES: &'static [bool] = &[#(#stage_angles),*];
            const TERMINAL_RESIDUAL_ANGLES: &'static [bool] = &[#(#terminal_angles),*];
            const NMEAS: usize = #nmeas;
            const MEASUREMENT_HUBER: &'static [f64] = #meas_huber;
            const PATH_LOWER: &'static [f64] = #pc_lo;
            const PATH_UPPER: &'static [f64] = #pc_hi;
            const PATH_SOFT: &'static [Option<__ocp_rt::SoftPenalty>] = #pc_soft;
            const PATH_USES_CONTROL: &'static [bool] = &[#(#path_uses_u),*];
            const TERMINAL_LOWER: &'static [f64] = #tc_lo;
            const TERMINAL_UPPER: &'static [f64] = #tc_hi;
            const TERMINAL_SOFT: &'static [Option<__ocp_rt::SoftPenalty>] = #tc_soft;
            const DYNAMICS_JAC_X_NZ: &'static [usize] = #dyn_jx_nz;
            const DYNAMICS_JAC_U_NZ: &'static [usize] = #dyn_ju_nz;
            const STAGE_JAC_X_NZ: &'static [usize] = #st_jx_nz;
            const STAGE_JAC_U_NZ: &'static [usize] = #st_ju_nz;
            const TERMINAL_JAC_X_NZ: &'static [usize] = #te_jx_nz;
            const PATH_JAC_X_NZ: &'static [usize] = #pc_jx_nz;
            const PATH_JAC_U_NZ: &'static [usize] = #pc_ju_nz;
            const TERMINAL_CONSTRAINT_JAC_X_NZ: &'static [usize] = #tc_jx_nz;
            const PATH_JAC_CONSTANT: &'static [bool] = &[#(#path_constant),*];
            const TERMINAL_CONSTRAINT_JAC_CONSTANT: &'static [bool] = &[#(#terminal_constant),*];
            const HAS_STAGE_COST: bool = #has_stage_cost;
            const HAS_TERMINAL_COST: bool = #has_terminal_cost;
            const HAS_EXACT_HESSIAN: bool = #exact;
            const STAGE_MULTIPLIERS: usize = #stage_multipliers;
            const TERMINAL_MULTIPLIERS: usize = #terminal_multipliers;
            const STAGE_HESSIAN_NZ: &'static [usize] = #stage_h_nz;
            const TERMINAL_HESSIAN_NZ: &'static [usize] = #terminal_h_nz;
            const CODEGEN_STATS: &'static [__ocp_rt::CodegenStats] = &[#(#stats),*];

            #(#methods)*
            #hessians
            #ode
        }
        };
    }
}

/// What is emitted when the declaration has errors: the type alone, so that
/// the user sees the real errors and not a cascade of "cannot find type".
pub fn stub(problem: &Problem) -> TokenStream {
    let Problem { attrs, vis, name, .. } = problem;
    quote! {
        #(#attrs)*
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
        #vis struct #name;
    }
}
