//! `ocp!`: an optimal control problem, declared symbolically, compiled into a
//! Rust type whose functions and exact Jacobians are straight-line code.
//!
//! The pipeline is `parse` (tokens into a typed AST with spans) -> `lower`
//! (names, checks with every error collected, integrator, derivatives) ->
//! `emit` (the `::ocp_runtime::OcpModel` implementation). See the crate
//! README and `ocp_runtime` for the language and the solvers.

mod ast;
mod emit;
mod lower;
mod parse;
mod sym;

use proc_macro::TokenStream;

/// Declares an optimal control problem and generates its model type.
///
/// ```ignore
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
/// ```
///
/// Sections: `horizon = N;`, `const a = .., b = ..;`, `state`, `control`,
/// `param` (each a list of names, `name[n]` for an indexed family),
/// `dynamics ode(euler | rk4, dt = .., steps = ..) { der(x) = ..; }` or
/// `dynamics discrete(dt = ..) { next(x) = ..; }`, `stage_residual { r; .. }`,
/// `terminal_residual { .. }`, `bounds { lo <= x <= hi; .. }`,
/// `path_constraints { lo <= g <= hi; soft(l1 = .., l2 = ..) g <= hi; }` and
/// `terminal_constraints { .. }`. Blocks take `let` bindings and
/// `for i in a..b { .. }` loops over compile-time ranges.
#[proc_macro]
pub fn ocp(input: TokenStream) -> TokenStream {
    let problem = syn::parse_macro_input!(input as ast::Problem);
    expand(&problem)
}

/// Declares a moving horizon estimator and generates its model type.
///
/// ```ignore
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
///     measurement { sqrt(sq(x) + sq(y)); angle atan2(y, x); }
///     bounds { -0.25 <= v <= 0.6; }
/// }
/// ```
///
/// The model is an `OcpModel` whose controls are the inputs: the stage
/// residual is the measurement rows then the inputs, the terminal residual
/// the measurement rows (`NMEAS` of them); rows marked `angle` are wrapped.
/// `ocp_runtime::Mhe` runs it with an arrival cost.
#[proc_macro]
pub fn mhe(input: TokenStream) -> TokenStream {
    let problem = syn::parse_macro_input!(input with parse::parse_mhe);
    expand(&problem)
}

fn expand(problem: &ast::Problem) -> TokenStream {
    let problem = problem;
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
    const S1: &str = r#"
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
}
