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
    match lower::lower(&problem) {
        Ok(model) => emit::emit(&problem, &model).into(),
        Err(err) => {
            let mut out = err.into_compile_error();
            out.extend(emit::stub(&problem));
            out.into()
        }
    }
}
