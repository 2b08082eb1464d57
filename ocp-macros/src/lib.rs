//! `ocp!`: an optimal control problem, declared symbolically, compiled into a
//! Rust type whose functions and exact Jacobians are straight-line code.
//!
//! The pipeline is `parse` (tokens into a typed AST with spans) -> `lower`
//! (names, checks with every error collected, integrator, derivatives) ->
//! `emit` (the `::ocp_runtime::OcpModel` implementation). See the crate
//! README and `ocp_runtime` for the language and the solvers.

#![warn(missing_docs)]

mod ast;
mod emit;
mod errors;
mod functions;
mod lower;
mod parse;
mod sym;

use proc_macro::TokenStream;

/// Declares an optimal control problem and generates its model type.
///
/// ```
/// use ocp_runtime::{ocp, OcpModel, RtiSolver, SolverSettings};
///
/// ocp! {
///     /// Unicycle, exact discretization.
///     pub struct Unicycle;
///     horizon = 37;
///     const delta = 0.25;
///     state x, y, theta;
///     control v, w;
///     dynamics discrete(dt = delta) {
///         next(x) = x + if abs(w) < 1e-6 { v * delta * cos(theta) }
///                       else { v / w * (sin(theta + delta * w) - sin(theta)) };
///         next(y) = y + if abs(w) < 1e-6 { v * delta * sin(theta) }
///                       else { v / w * (cos(theta) - cos(theta + delta * w)) };
///         next(theta) = theta + delta * w;
///     }
///     stage_residual { sq(x); sqrt(5.0) * y; sq(theta); sq(v); sq(w); }
///     bounds { -0.6 <= v <= 0.6; -2 <= x <= 2; }
/// }
///
/// # fn main() -> Result<(), ocp_runtime::SolverError> {
/// assert_eq!((Unicycle::NX, Unicycle::NU, Unicycle::NY), (3, 2, 5));
/// // The squared rows' Jacobians vanish at the zero guess: a
/// // Levenberg-Marquardt term keeps the Gauss-Newton QP strictly convex.
/// let mut mpc = RtiSolver::<Unicycle>::new(SolverSettings::default().levenberg_marquardt(1e-2))?;
/// mpc.set_weights_diagonal(&[1.0; 5])?;
/// mpc.prepare()?;
/// let step = mpc.feedback(&[1.0, 0.5, 0.0])?;
/// assert!(step.qp_status.is_usable(), "{step:?}");
/// assert!(mpc.control()[0].abs() <= 0.6 + 1e-6, "{:?}", mpc.control());
/// # Ok(())
/// # }
/// ```
///
/// Every other construct of the language, in one declaration: constants
/// and constant arrays, indexed families of states and controls, stage
/// parameters, `let` bindings and compile-time loops, a general
/// (economic) cost beside least-squares rows, hard and soft path
/// constraints (`with_terminal`: on stage N too) and terminal
/// constraints.
///
/// ```
/// use ocp_runtime::{ocp, OcpModel, RtiSolver, SolverSettings};
///
/// ocp! {
///     /// Two carts on a line, each pushed by its own force.
///     pub struct Carts;
///     horizon = 20;
///     const carts = 2, dt = 0.1;
///     const mass = [1.0, 2.0];
///     state p[carts], v[carts];
///     control f[carts];
///     param gap;
///     dynamics ode(rk4, dt = dt, steps = 2) {
///         for i in 0..carts {
///             der(p[i]) = v[i];
///             der(v[i]) = f[i] / mass[i];
///         }
///     }
///     stage_residual { for i in 0..carts { p[i]; v[i]; f[i]; } }
///     stage_cost { let spread = p[1] - p[0]; 0.1 * sq(spread - gap); }
///     terminal_residual { for i in 0..carts { p[i]; v[i]; } }
///     bounds { for i in 0..carts { -1.0 <= f[i] <= 1.0; } }
///     path_constraints(with_terminal) {
///         p[1] - p[0] >= 0.2;
///         soft(l1 = 10.0, l2 = 1.0) v[0] + v[1] <= 1.0;
///     }
///     terminal_constraints { -0.5 <= v[0] <= 0.5; }
/// }
///
/// # fn main() -> Result<(), ocp_runtime::SolverError> {
/// assert_eq!((Carts::NX, Carts::NU, Carts::NP), (4, 2, 1));
/// assert!(Carts::HAS_STAGE_COST && Carts::HAS_EXACT_HESSIAN);
/// let mut mpc = RtiSolver::<Carts>::new(SolverSettings::default())?;
/// mpc.set_weights_diagonal(&[1.0; 6])?;
/// mpc.set_parameters_all(&[0.5])?;
/// let report = mpc.solve(&[0.0, 0.5, 0.0, 0.0])?;
/// assert!(report.converged);
/// let last = mpc.state(mpc.horizon())?;
/// assert!(last[1] - last[0] >= 0.2 - 1e-6);
/// # Ok(())
/// # }
/// ```
///
/// Sections: `horizon = N;`, `const a = .., b = ..;`, `state`, `control`,
/// `param` (each a list of names, `name[n]` for an indexed family),
/// `dynamics ode(euler | rk4, dt = .., steps = ..) { der(x) = ..; }` or
/// `dynamics discrete(dt = ..) { next(x) = ..; }`, `stage_residual { r; .. }`,
/// `terminal_residual { .. }` (least-squares rows, weighted at run time),
/// `stage_cost { c; .. }` and `terminal_cost { .. }` (any smooth
/// expressions, summed into the cost: economic MPC), `bounds { lo <= x <= hi; .. }`,
/// `path_constraints { lo <= g <= hi; soft(l1 = .., l2 = ..) g <= hi; }` and
/// `terminal_constraints { .. }`. Blocks take `let` bindings and
/// `for i in a..b { .. }` loops over compile-time ranges; `const` names
/// numbers and arrays of numbers (`const k = [1.0, 2.0];`, indexed by
/// compile-time integers such as loop variables: `k[i]`). Limits, each a
/// compile error at its span: a family holds at most 10,000 scalars, a
/// declaration unrolls at most 100,000 loop iterations in all and builds at
/// most 2,000,000 expression nodes, and no divisor may fold to zero.
///
/// The generated code names the runtime `::ocp_runtime`. Under a renamed
/// dependency (`my_ocp = { package = "ocp-runtime", .. }`), say so on the
/// struct, as serde's `#[serde(crate = "..")]` does:
/// `#[ocp(crate = "my_ocp")] pub struct Name;` (in `mhe!` too).
///
/// Besides the functions and their Jacobians, the model carries the exact
/// Hessians of its stage and terminal Lagrangians (the residuals, the
/// costs, the dynamics through the integrator and the constraints, each
/// contracted with a multiplier), for `Hessian::Exact` and for the general
/// costs' curvature; see `OcpModel::stage_hessian`.
#[proc_macro]
pub fn ocp(input: TokenStream) -> TokenStream {
    let problem = syn::parse_macro_input!(input as ast::Problem);
    expand(&problem)
}

/// Declares a moving horizon estimator and generates its model type.
///
/// ```
/// use ocp_runtime::{mhe, Mhe, MheSettings, OcpModel};
///
/// mhe! {
///     pub struct RelativePose;
///     window = 30;                       // N_E intervals, N_E + 1 measurements
///     const delta = 0.1;
///     state x, y, theta;
///     input v, w, vo, wo;                // estimated, with measured values (odometry)
///     dynamics ode(euler, dt = delta) {
///         der(x) = v * cos(theta) - vo + y * wo;
///         der(y) = v * sin(theta) - x * wo;
///         der(theta) = w - wo;
///     }
///     measurement { huber(0.05) sqrt(sq(x) + sq(y)); angle atan2(y, x); }
///     bounds { -0.25 <= v <= 0.6; }
/// }
///
/// # fn main() -> Result<(), ocp_runtime::SolverError> {
/// assert_eq!((RelativePose::NX, RelativePose::NMEAS), (3, 2));
/// let mut mhe = Mhe::<RelativePose>::new(MheSettings::default(), &[100.0, 100.0], &[10.0; 4])?;
/// mhe.initialize(&[1.0, 0.5, 0.0], &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])?;
/// let (range, bearing) = ((1.25f64).sqrt(), (0.5f64).atan2(1.0));
/// let report = mhe.update(Some(&[range, bearing]), Some(&[0.0; 4]))?;
/// assert_eq!(report.samples, 1);
/// # Ok(())
/// # }
/// ```
///
/// The model is an `OcpModel` whose controls are the inputs: the stage
/// residual is the measurement rows then the inputs, the terminal residual
/// the measurement rows (`NMEAS` of them); rows marked `angle` are wrapped.
/// A row marked `huber(k)` has the Huber penalty instead of the square:
/// linear beyond a residual of `k` (in the row's units), so that an outlier
/// pulls the estimate by a bounded amount (`MEASUREMENT_HUBER`; the
/// estimator reweights the row at every Gauss-Newton iteration).
/// `ocp_runtime::Mhe` runs it with an arrival cost.
#[proc_macro]
pub fn mhe(input: TokenStream) -> TokenStream {
    let problem = syn::parse_macro_input!(input with parse::parse_mhe);
    expand(&problem)
}

fn expand(problem: &ast::Problem) -> TokenStream {
    match lower::lower(problem) {
        Ok(model) => emit::emit(problem, &model).into(),
        Err(err) => {
            let mut out = err.into_compile_error();
            out.extend(emit::stub(problem));
            out.into()
        }
    }
}

#[cfg(test)]
mod tests {
    //! The pipeline outside the proc-macro boundary, on the S1 declaration.

    use super::*;

    /// The S1 model of `generated-examples` (three aerial robots).
    pub(super) const S1: &str = r#"
        pub struct S1;
        horizon = 20;
        const delta = 0.2, rc = 0.225, rp = 0.3, robots = 3;
        state x[robots], y[robots], z[robots], theta[robots];
        control vx[robots], vz[robots], wz[robots];
        param vxo, vyo, vzo, wzo;
        dynamics ode(euler, dt = delta) {
            for i in 0..robots {
                der(x[i]) = vx[i] * cos(theta[i]) - vxo + y[i] * wzo;
                der(y[i]) = vx[i] * sin(theta[i]) - vyo - x[i] * wzo;
                der(z[i]) = vz[i] - vzo;
                der(theta[i]) = wz[i] - wzo;
            }
        }
        stage_residual {
            for i in 0..robots { x[i]; } for i in 0..robots { y[i]; }
            for i in 0..robots { z[i]; } for i in 0..robots { theta[i]; }
            for i in 0..robots { vx[i]; } for i in 0..robots { vz[i]; } for i in 0..robots { wz[i]; }
        }
        terminal_residual {
            for i in 0..robots { x[i]; } for i in 0..robots { y[i]; }
            for i in 0..robots { z[i]; } for i in 0..robots { theta[i]; }
        }
        bounds {
            for i in 0..robots {
                0.0 <= x[i] <= 6.0; -3.0 <= y[i] <= 3.0; 0.0 <= z[i] <= 1.0;
                -0.25 <= vx[i] <= 0.6; -0.25 <= vz[i] <= 0.6; -0.7 <= wz[i] <= 0.7;
            }
        }
        path_constraints(with_terminal) {
            for i in 0..robots {
                for j in i + 1..robots {
                    1.0 - (sq(x[i] - x[j]) + sq(y[i] - y[j]) + sq(z[i] - z[j])) / (4.0 * sq(rc)) <= 0.0;
                }
            }
            for i in 0..robots { 1.0 - (sq(x[i]) + sq(y[i]) + sq(z[i])) / sq(rc + rp) <= 0.0; }
        }
    "#;

    #[test]
    fn s1_lowers_with_the_expected_structure() {
        let t0 = std::time::Instant::now();
        let problem: ast::Problem = syn::parse_str(S1).unwrap();
        let model = lower::lower(&problem).unwrap();
        let code = emit::emit(&problem, &model).to_string();
        let elapsed = t0.elapsed();
        let (nx, nu) = (model.nx(), model.nu());
        assert_eq!((nx, nu, model.np()), (12, 9, 4));
        // dF/dx of the Euler step: the identity, plus per robot d x/d theta,
        // d y/d theta, and the coupling through wzo (x <- y, y <- x): 12 + 6 + 6.
        let jx: usize = model.dynamics.jac_x.iter().flatten().filter(|&&d| d != sym::Graph::ZERO).count();
        assert_eq!(jx, 24);
        // dF/du: per robot d x/d vx, d y/d vx, d z/d vz, d theta/d wz.
        let ju: usize = model.dynamics.jac_u.iter().flatten().filter(|&&d| d != sym::Graph::ZERO).count();
        assert_eq!(ju, 12);
        let g = &model.graph;
        let mut roots: Vec<sym::Id> = model.dynamics.values.clone();
        roots.extend(model.dynamics.jac_x.iter().flatten().chain(model.dynamics.jac_u.iter().flatten()));
        let (dag, tree) = (g.dag_ops(&roots), g.tree_ops(&roots));
        assert!((dag as u128) < tree, "shared subexpressions must save operations: {dag} vs {tree}");
        let f_ops = g.dag_ops(&model.dynamics.values);
        let mut croots: Vec<sym::Id> = model.path_fn.values.clone();
        croots.extend(model.path_fn.jac_x.iter().flatten());
        eprintln!(
            "S1: expansion {elapsed:?}, emitted {} bytes; F alone {f_ops} ops; dynamics_jac {dag} ops (tree {tree}; \
             dense forward mode would be about {} ops), {} of {} entries nonzero; path_constraints_jac {} ops (tree {})",
            code.len(),
            f_ops * (1 + nx + nu),
            jx + ju + nx,
            nx * (nx + nu) + nx,
            g.dag_ops(&croots),
            g.tree_ops(&croots)
        );
    }

    /// A ring of coupled nonlinear states under RK4 with several steps:
    /// its Jacobian and Hessian run to thousands of operations.
    const RING: &str = r#"
        pub struct Ring;
        horizon = 10;
        const n = 8;
        state x[n];
        control u;
        dynamics ode(rk4, dt = 0.1, steps = 4) {
            for i in 0..n - 1 { der(x[i]) = sin(x[i + 1]) * x[i] + u; }
            der(x[n - 1]) = cos(x[0]) - u * x[n - 1];
        }
        stage_residual { for i in 0..n { x[i]; } u; }
    "#;

    #[test]
    fn long_functions_are_emitted_in_bounded_parts() {
        let problem: ast::Problem = syn::parse_str(RING).unwrap();
        let model = lower::lower(&problem).unwrap();
        let code = emit::emit(&problem, &model).to_string();
        // Each part is a function of its own: its `let`s are its statements
        // and the values it reads from earlier parts.
        let parts: Vec<&str> = code.split("fn __part").skip(1).collect();
        let lets = |s: &str| s.matches(": f64 =").count();
        let longest = parts.iter().map(|p| lets(p.split("fn ").next().unwrap())).max().unwrap();
        let mut roots: Vec<sym::Id> = model.dynamics.values.clone();
        roots.extend(model.dynamics.jac_x.iter().flatten().chain(model.dynamics.jac_u.iter().flatten()));
        let ops = model.graph.dag_ops(&roots);
        assert!(ops > 3 * emit::PART_LEN, "the test needs a long Jacobian: {ops} operations");
        assert!(parts.len() > 3 && longest <= 2 * emit::PART_LEN, "{} parts, the longest {longest} lets", parts.len());
        eprintln!("ring: dynamics_jac {ops} operations; {} parts in all functions, the longest {longest} lets", parts.len());
    }
}

#[cfg(test)]
mod fuzz {
    //! Mutation fuzzing of the whole pipeline outside the proc-macro
    //! boundary: token-level mutations of the shipped declarations must
    //! never panic, and every rejection must be a spanned compile error.

    use super::*;
    use proc_macro2::{TokenStream, TokenTree};
    use std::str::FromStr;

    /// The S5 declaration of `generated-examples` (quartic residuals).
    const S5: &str = r#"
        pub struct U;
        horizon = 37;
        const delta = 0.25;
        state x, y, theta;
        control v, w;
        dynamics discrete(dt = delta) {
            let small = 1e-3;
            next(x) = x + if abs(w) < small { v * delta * cos(theta) } else { v / w * (sin(theta + delta * w) - sin(theta)) };
            next(y) = y + if abs(w) < small { v * delta * sin(theta) } else { v / w * (cos(theta) - cos(theta + delta * w)) };
            next(theta) = theta + delta * w;
        }
        stage_residual { sq(x); y; sq(theta); sq(v); sq(w); }
        bounds { -2.0 <= x <= 2.0; -0.6 <= v <= 0.6; -PI / 4.0 <= w <= PI / 4.0; }
        path_constraints(with_terminal) { soft(l1 = 10.0, l2 = 1.0) sq(x) + sq(y) >= 0.01; }
    "#;

    const MHE: &str = r#"
        pub struct E;
        window = 30;
        const delta = 0.1;
        state x, y, theta;
        input v, w, vo, wo;
        dynamics ode(euler, dt = delta) {
            der(x) = v * cos(theta) - vo + y * wo;
            der(y) = v * sin(theta) - x * wo;
            der(theta) = w - wo;
        }
        measurement { huber(0.05) sqrt(sq(x) + sq(y)); huber(0.02) angle atan2(y, x); }
        bounds { -0.25 <= v <= 0.6; }
    "#;

    /// A small deterministic generator (xorshift), to keep the crate free of dependencies.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
        fn below(&mut self, n: usize) -> usize {
            (self.next() % n.max(1) as u64) as usize
        }
    }

    fn flatten(ts: TokenStream, out: &mut Vec<TokenTree>) {
        for tt in ts {
            out.push(tt);
        }
    }

    /// One random mutation of a token list, recursing into groups.
    fn mutate(tokens: &mut Vec<TokenTree>, pool: &[TokenTree], rng: &mut Rng) {
        if tokens.is_empty() {
            tokens.push(pool[rng.below(pool.len())].clone());
            return;
        }
        let i = rng.below(tokens.len());
        match rng.below(6) {
            0 => {
                tokens.remove(i);
            }
            1 => {
                let t = tokens[i].clone();
                tokens.insert(i, t);
            }
            2 => {
                let j = rng.below(tokens.len());
                tokens.swap(i, j);
            }
            3 | 4 => tokens[i] = pool[rng.below(pool.len())].clone(),
            _ => {
                if let TokenTree::Group(g) = &tokens[i] {
                    let mut inner = Vec::new();
                    flatten(g.stream(), &mut inner);
                    mutate(&mut inner, pool, rng);
                    let mut ng = proc_macro2::Group::new(g.delimiter(), inner.into_iter().collect());
                    ng.set_span(g.span());
                    tokens[i] = TokenTree::Group(ng);
                } else {
                    tokens.insert(i, pool[rng.below(pool.len())].clone());
                }
            }
        }
    }

    /// Every token of the sources, at every depth: the mutations' alphabet.
    fn pool_of(sources: &[&str]) -> Vec<TokenTree> {
        fn walk(ts: TokenStream, out: &mut Vec<TokenTree>) {
            for tt in ts {
                if let TokenTree::Group(g) = &tt {
                    walk(g.stream(), out);
                }
                out.push(tt);
            }
        }
        let mut pool = Vec::new();
        for s in sources {
            walk(TokenStream::from_str(s).unwrap(), &mut pool);
        }
        for extra in
            ["0", "-1", "1e400", "0.0", "x", "for", "in", "..", "<=", "==", "^", ";", "soft", "angle", "huber", "der", "next", "[", "]"]
        {
            if let Ok(ts) = TokenStream::from_str(extra) {
                pool.extend(ts);
            }
        }
        pool
    }

    /// The pipeline on one token stream: Ok(true) if it compiled, Ok(false)
    /// if it was rejected with errors, Err if anything panicked.
    fn run(ts: TokenStream, mhe: bool) -> std::thread::Result<bool> {
        std::panic::catch_unwind(move || {
            let parsed = if mhe { syn::parse::Parser::parse2(parse::parse_mhe, ts) } else { syn::parse2::<ast::Problem>(ts) };
            match parsed {
                Err(e) => {
                    assert!(!e.to_compile_error().is_empty());
                    false
                }
                Ok(problem) => match lower::lower(&problem) {
                    Ok(model) => {
                        let _ = emit::emit(&problem, &model);
                        true
                    }
                    Err(e) => {
                        assert!(!e.to_compile_error().is_empty());
                        false
                    }
                },
            }
        })
    }

    #[test]
    fn mutated_declarations_never_panic() {
        let sources: [(&str, bool); 3] = [(S5, false), (MHE, true), (tests::S1, false)];
        let pool = pool_of(&sources.map(|s| s.0));
        // FUZZ_RUNS and FUZZ_SEED run longer campaigns by hand.
        let seed = std::env::var("FUZZ_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(0x9e3779b97f4a7c15u64);
        let mut rng = Rng(seed.max(1));
        let (mut accepted, mut rejected) = (0, 0);
        let runs: usize = std::env::var("FUZZ_RUNS").ok().and_then(|v| v.parse().ok()).unwrap_or(5000);
        for k in 0..runs {
            let (src, mhe) = sources[k % sources.len()];
            let mut tokens = Vec::new();
            flatten(TokenStream::from_str(src).unwrap(), &mut tokens);
            for _ in 0..1 + rng.below(4) {
                mutate(&mut tokens, &pool, &mut rng);
            }
            let ts: TokenStream = tokens.into_iter().collect();
            let text = ts.to_string();
            match run(ts, mhe) {
                Ok(true) => accepted += 1,
                Ok(false) => rejected += 1,
                Err(_) => panic!("the pipeline panicked on mutation {k}:\n{text}"),
            }
        }
        // The mutations must exercise both outcomes, or the test proves little.
        assert!(accepted >= 10 && rejected > 1000, "accepted {accepted}, rejected {rejected}");
        eprintln!("fuzz: {runs} mutated declarations, {accepted} accepted, {rejected} rejected with spanned errors, no panic");
    }
}
