//! The lowering on small declarations: the values, constraints, bounds and
//! Hessians it builds (evaluated by the graph's interpreter), and the error
//! of each rule a declaration can break. The trybuild cases and the
//! finite-difference tests of `ocp-tests` check the same through rustc; these
//! run in the crate's own unit tests, where a mutation campaign can afford them.

use super::*;
use crate::parse;

const HEAD: &str = "pub struct T; horizon = 5; state x, y; control u; param p;";
const DYN: &str = "dynamics discrete { next(x) = x + u; next(y) = y * p; }";
const OBJ: &str = "stage_residual { x; u; }";
/// The point `(x, y, u, p)` the values are evaluated at.
const AT: [f64; 4] = [1.5, -0.7, 0.4, 2.0];

fn lowered(src: &str) -> Result<Model, Vec<String>> {
    let problem: Problem = syn::parse_str(src).unwrap_or_else(|e| panic!("does not parse: {e}\n{src}"));
    lower(&problem).map_err(|e| e.into_iter().map(|e| e.to_string()).collect())
}

fn lowered_mhe(src: &str) -> Result<Model, Vec<String>> {
    let problem = syn::parse::Parser::parse_str(parse::parse_mhe, src).unwrap_or_else(|e| panic!("does not parse: {e}\n{src}"));
    lower(&problem).map_err(|e| e.into_iter().map(|e| e.to_string()).collect())
}

/// The declaration `HEAD` followed by `items`, lowered without errors.
fn ocp(items: &str) -> Model {
    let src = format!("{HEAD} {items}");
    lowered(&src).unwrap_or_else(|e| panic!("rejected: {e:?}\n{src}"))
}

/// Asserts that `HEAD` followed by `items` is rejected with an error that
/// contains `needle`, and returns every error.
fn rejects(items: &str, needle: &str) -> Vec<String> {
    rejects_src(&format!("{HEAD} {items}"), needle)
}

fn rejects_src(src: &str, needle: &str) -> Vec<String> {
    match lowered(src) {
        Ok(_) => panic!("accepted, expected an error containing {needle:?}:\n{src}"),
        Err(errors) => {
            assert!(errors.iter().any(|e| e.contains(needle)), "expected an error containing {needle:?}, got {errors:?}\n{src}");
            errors
        }
    }
}

fn eval(m: &Model, roots: &[Id]) -> Vec<f64> {
    m.graph.eval(roots, &AT)
}

fn assert_close(got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "got {got:?}, want {want:?}");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= tol * (1.0 + w.abs()), "entry {i}: got {g}, want {w} (all: {got:?})");
    }
}

#[test]
fn expressions_lower_to_their_values() {
    let m = ocp(&format!(
        "{DYN} const c = 2.0, arr = [1.0, 3.0, 5.0];
         stage_residual {{
             x * u; x / u; x - u; -x + y; c * PI; pi; arr[2] * x; 2.0 * {{ x }}; x.sin(); p * y;
             let a = x * 3.0; a;
             for i in 0..=2 {{ arr[i] * u; }}
             if x < 1.5 {{ 1.0 }} else {{ 2.0 }}; if x <= 1.5 {{ 1.0 }} else {{ 2.0 }};
             if x > 1.5 {{ 1.0 }} else {{ 2.0 }}; if x >= 1.5 {{ 1.0 }} else {{ 2.0 }};
             if y < x {{ u }} else {{ p }};
         }}"
    ));
    let [x, y, u, p] = AT;
    let pi = std::f64::consts::PI;
    let want =
        [x * u, x / u, x - u, -x + y, 2.0 * pi, pi, 5.0 * x, 2.0 * x, x.sin(), p * y, 3.0 * x, u, 3.0 * u, 5.0 * u, 2.0, 1.0, 2.0, 1.0, u];
    assert_close(&eval(&m, &m.stage_residual.values), &want, 1e-15);
    assert_eq!(m.stage_angles, vec![false; want.len()]);
    assert_close(&eval(&m, &m.dynamics.values), &[x + u, y * p], 1e-15);
    assert_eq!((m.nx(), m.nu(), m.np(), m.horizon, m.nmeas), (2, 1, 1, 5, 0));
}

#[test]
fn costs_are_summed_and_flagged() {
    let m = ocp(&format!("{DYN} stage_cost {{ sq(x); 2.0 * u; }}"));
    let [x, _, u, _] = AT;
    assert!(m.has_stage_cost && !m.has_terminal_cost);
    assert_close(&eval(&m, &m.stage_cost.values), &[x * x + 2.0 * u], 1e-15);
    assert_close(&eval(&m, &m.terminal_cost.values), &[0.0], 0.0);
    let m = ocp(&format!("{DYN} terminal_cost {{ sq(y); y; }}"));
    assert!(!m.has_stage_cost && m.has_terminal_cost);
    assert_close(&eval(&m, &m.terminal_cost.values), &[AT[1] * AT[1] + AT[1]], 1e-15);
}

/// The second differences of a function of the inputs, at `at`.
fn second_difference(f: &dyn Fn(&[f64]) -> f64, at: &[f64], i: usize, j: usize) -> f64 {
    let h = 1e-4;
    let shifted = |di: f64, dj: f64| {
        let mut v = at.to_vec();
        v[i] += di;
        v[j] += dj;
        f(&v)
    };
    (shifted(h, h) - shifted(h, -h) - shifted(-h, h) + shifted(-h, -h)) / (4.0 * h * h)
}

/// Checks a lower-triangular Hessian of `sum_k lam_k f_k` in the first
/// `nvars` inputs against second differences; the multipliers follow the
/// states, controls and parameters in the inputs.
fn check_hessian(m: &Model, h: &[Vec<Id>], parts: &[Id], nvars: usize) {
    let base = m.nx() + m.nu() + m.np();
    let mut at: Vec<f64> = AT.to_vec();
    at.extend((0..parts.len()).map(|k| 0.3 + 0.7 * k as f64));
    let lagrangian = |v: &[f64]| m.graph.eval(parts, v).iter().enumerate().map(|(k, f)| v[base + k] * f).sum::<f64>();
    assert_eq!(h.len(), nvars);
    for (i, nodes) in h.iter().enumerate() {
        let row = m.graph.eval(nodes, &at);
        for (j, &hij) in row.iter().enumerate() {
            if j > i {
                assert_eq!(nodes[j], Graph::ZERO, "the upper triangle is left zero");
                continue;
            }
            let fd = second_difference(&lagrangian, &at, i, j);
            assert!((hij - fd).abs() < 1e-5 * (1.0 + fd.abs()), "H[{i}][{j}] = {hij}, second differences {fd}");
        }
    }
}

#[test]
fn hessians_are_those_of_the_lagrangians() {
    let m = ocp("dynamics discrete { next(x) = x * sin(u) + p; next(y) = y * y * u; }
         stage_residual { x * y; u * u * p; }
         terminal_residual { x * x * y; }
         stage_cost { x * u * u; }
         terminal_cost { sin(y) * x; }
         path_constraints { x * x + u * y <= 1.0; }
         terminal_constraints { y * y * y >= -2.0; }");
    let mut stage_parts = m.stage_residual.values.clone();
    stage_parts.extend(&m.stage_cost.values);
    stage_parts.extend(&m.dynamics.values);
    stage_parts.extend(&m.path_fn.values);
    let hessians = m.hessians.as_ref().expect("the Hessians");
    check_hessian(&m, &hessians.stage, &stage_parts, 3);
    let mut terminal_parts = m.terminal_residual.values.clone();
    terminal_parts.extend(&m.terminal_cost.values);
    terminal_parts.extend(&m.terminal_fn.values);
    check_hessian(&m, &hessians.terminal, &terminal_parts, 2);
}

/// One RK4 or Euler sample of `der(x) = -x y + u, der(y) = p sin(x)`.
fn integrate(rk4: bool, dt: f64, steps: usize) -> [f64; 2] {
    let [mut x, mut y, u, p] = AT;
    let f = |x: f64, y: f64| [-x * y + u, p * x.sin()];
    let h = dt / steps as f64;
    for _ in 0..steps {
        if rk4 {
            let k1 = f(x, y);
            let k2 = f(x + h / 2.0 * k1[0], y + h / 2.0 * k1[1]);
            let k3 = f(x + h / 2.0 * k2[0], y + h / 2.0 * k2[1]);
            let k4 = f(x + h * k3[0], y + h * k3[1]);
            x += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]);
            y += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]);
        } else {
            let k = f(x, y);
            x += h * k[0];
            y += h * k[1];
        }
    }
    [x, y]
}

#[test]
fn integrators_match_a_hand_integration() {
    for (integrator, rk4, steps) in [("rk4", true, 2), ("euler", false, 3), ("rk4", true, 1)] {
        let m =
            ocp(&format!("dynamics ode({integrator}, dt = 0.3, steps = {steps}) {{ der(x) = -x * y + u; der(y) = p * sin(x); }} {OBJ}"));
        assert_close(&eval(&m, &m.dynamics.values), &integrate(rk4, 0.3, steps), 1e-14);
        let [x, y, u, p] = AT;
        assert_close(&eval(&m, m.ode.as_ref().expect("an ODE")), &[-x * y + u, p * x.sin()], 1e-15);
        assert_eq!(m.dt, Some(0.3));
    }
    let m = ocp(&format!("dynamics ode(euler, dt = 0.3) {{ der(x) = -x * y + u; der(y) = p * sin(x); }} {OBJ}"));
    assert_close(&eval(&m, &m.dynamics.values), &integrate(false, 0.3, 1), 1e-14);
}

#[test]
fn dynamics_rules() {
    let ode = |body: &str| format!("dynamics ode(euler, dt = 0.1) {{ {body} }} {OBJ}");
    rejects(&ode("der(x) = u; der(y) = x; x + 1.0;"), "expected an equation `der(x) = ..;`");
    rejects(&ode("der(x) = u; next(y) = x;"), "does not fit `dynamics ode`");
    rejects(&ode("der(x) = u; der(u) = x;"), "takes a state; this is a control");
    rejects(&ode("der(x) = u; der(x) = x;"), "state `x` has two equations");
    rejects(&ode("der(x) = u;"), "no equation for state `y`");
    for steps in [0, 1001] {
        rejects(&format!("dynamics ode(rk4, dt = 0.1, steps = {steps}) {{ der(x) = u; der(y) = x; }} {OBJ}"), "between 1 and 1000");
    }
    ocp(&format!("dynamics ode(euler, dt = 0.1, steps = 1000) {{ der(x) = u; der(y) = x; }} {OBJ}"));
    rejects(&format!("dynamics ode(rk4, dt = 0.0) {{ der(x) = u; der(y) = x; }} {OBJ}"), "must be positive, found 0");
    rejects(&format!("dynamics ode(rk4, dt = -0.1) {{ der(x) = u; der(y) = x; }} {OBJ}"), "must be positive");
}

#[test]
fn the_estimators_residuals_are_the_outputs_then_the_inputs() {
    let src = "pub struct E; window = 4; state x, y; input v, w;
        dynamics discrete { next(x) = x + v; next(y) = y + w; }
        measurement { x + y; huber(0.5) angle atan2(y, x); }";
    let m = lowered_mhe(src).unwrap_or_else(|e| panic!("{e:?}"));
    let [x, y, v, w] = AT;
    assert_eq!(m.nmeas, 2);
    assert_close(&eval(&m, &m.stage_residual.values), &[x + y, y.atan2(x), v, w], 1e-15);
    assert_eq!(m.stage_angles, [false, true, false, false]);
    assert_close(&eval(&m, &m.terminal_residual.values), &[x + y, y.atan2(x)], 1e-15);
    assert_eq!(m.terminal_angles, [false, true]);
    assert_eq!(m.measurement_huber, [f64::INFINITY, 0.5]);
    let no_measurement = "pub struct E; window = 4; state x; input v; dynamics discrete { next(x) = x + v; }";
    let errors = lowered_mhe(no_measurement).err().expect("rejected");
    assert!(errors.iter().any(|e| e.contains("needs `measurement")), "{errors:?}");
    for (k, needle) in [("0.0", "must be positive, this is 0"), ("-1.0", "must be positive")] {
        let src =
            format!("pub struct E; window = 4; state x; input v; dynamics discrete {{ next(x) = x + v; }} measurement {{ huber({k}) x; }}");
        let errors = lowered_mhe(&src).err().expect("rejected");
        assert!(errors.iter().any(|e| e.contains(needle)), "{errors:?}");
    }
    let src = "pub struct E; window = 4; state x; input v; dynamics discrete { next(x) = x + v; } measurement { x + v; }";
    let errors = lowered_mhe(src).err().expect("rejected");
    assert!(errors.iter().any(|e| e.contains("cannot appear in the measurement function")), "{errors:?}");
}

#[test]
fn constraints_lower_to_rows_with_their_ends() {
    let m = ocp(&format!(
        "{DYN} {OBJ} path_constraints {{
             x <= 1.0; 2.0 <= y; x - u >= y; u == 0.5; -1.0 <= x + y <= 2.0; 3.0 >= u * x >= -3.0;
             soft(l1 = 1.0, l2 = 2.5) y <= 4.0; soft(l1 = 0.0, l2 = 2.5) x >= -4.0; soft(l1 = 3.0) x + u <= 1.0;
             1.0 <= x * u <= 1.0; 3.0 <= y;
         }}"
    ));
    let [x, y, u, _] = AT;
    let inf = f64::INFINITY;
    let want = [
        (x, -inf, 1.0, None),
        (y, 2.0, inf, None),
        (x - u - y, 0.0, inf, None),
        (u, 0.5, 0.5, None),
        (x + y, -1.0, 2.0, None),
        (u * x, -3.0, 3.0, None),
        (y, -inf, 4.0, Some((1.0, 2.5))),
        (x, -4.0, inf, Some((0.0, 2.5))),
        (x + u, -inf, 1.0, Some((3.0, 0.0))),
        (x * u, 1.0, 1.0, None),
        (y, 3.0, inf, None),
    ];
    assert_eq!(m.path.len(), want.len());
    let values = eval(&m, &m.path_fn.values);
    for (k, (c, (g, lo, hi, soft))) in m.path.iter().zip(want).enumerate() {
        assert!((values[k] - g).abs() < 1e-15, "row {k}: g = {}, want {g}", values[k]);
        assert_eq!((c.lo, c.hi, c.soft), (lo, hi, soft), "row {k}");
    }
    assert!(m.terminal.is_empty());
}

#[test]
fn with_terminal_copies_the_state_rows() {
    let m = ocp(&format!("{DYN} {OBJ} path_constraints(with_terminal) {{ soft(l2 = 2.0) x + y <= 1.0; -2.0 <= y; }}"));
    assert_eq!(m.terminal.len(), 2);
    let values = eval(&m, &m.terminal_fn.values);
    assert_close(&values, &[AT[0] + AT[1], AT[1]], 1e-15);
    assert_eq!((m.terminal[0].lo, m.terminal[0].hi, m.terminal[0].soft), (f64::NEG_INFINITY, 1.0, Some((0.0, 2.0))));
    assert_eq!((m.terminal[1].lo, m.terminal[1].hi), (-2.0, f64::INFINITY));
    rejects(&format!("{DYN} {OBJ} path_constraints(with_terminal) {{ x <= 1.0; x + u <= 1.0; }}"), "path constraint 1 uses a control");
}

#[test]
fn constraint_rules() {
    let path = |rows: &str| format!("{DYN} {OBJ} path_constraints {{ {rows} }}");
    rejects(&path("angle x <= 1.0;"), "`angle` marks residual and measurement rows, not constraints");
    rejects(&path("huber(1.0) x <= 1.0;"), "marks `mhe!` measurement rows, not constraints");
    rejects(&path("next(x) = 1.0;"), "a constraint is `lo <= g <= hi;`");
    rejects(&path("soft(l1 = -1.0) x <= 1.0;"), "must not be negative, found -1");
    rejects(&path("soft(l2 = -1.0) x <= 1.0;"), "must not be negative");
    rejects(&path("x + y;"), "a constraint needs a comparison");
    rejects(&path("x < 1.0;"), "a comparison belongs in an `if` condition or a constraint row");
    rejects(&path("1.0 <= x <= y;"), "both ends must be compile-time constants");
    rejects(&path("1.0 <= x >= 0.0;"), "(both `<=` or both `>=`)");
    rejects(&path("0.0 == x == 0.0;"), "(both `<=` or both `>=`)");
    rejects(&path("2.0 <= x <= 1.0;"), "empty constraint: lower end 2 is above upper end 1");
    rejects(&path("2.0 >= x >= 3.0;"), "empty constraint: lower end 3 is above upper end 2");
    rejects(&path("1.0 <= 2.0;"), "does not depend on any state or control");
    rejects(&path("soft(l1 = 1.0) x == 1.0;"), "an equality constraint cannot be soft");
    rejects(&path("x <= 1.0 <= 2.0 <= 3.0;"), "expected `g <= hi`");
    rejects(&format!("{DYN} {OBJ} terminal_constraints {{ u <= 1.0; }}"), "control `u` cannot appear in `terminal_constraints`");
}

#[test]
fn bounds_take_every_form() {
    let src = "pub struct T; horizon = 3; const c = 2.0, arr = [0.5, 1.5];
        state x[9]; control u[6];
        dynamics discrete { for i in 0..9 { next(x[i]) = x[i]; } }
        stage_residual { x[0]; }
        bounds {
            x[0] <= 1.0; x[1] >= 2.0; 3.0 <= x[2]; 4.0 >= x[3]; x[4] == 5.0; 6.0 <= x[5] <= 7.0; 9.0 >= x[6] >= 8.0;
            5.5 == x[7]; 1.0 <= x[8] <= 1.0;
            -PI / 4.0 <= u[0] <= c * 2.0; arr[1] <= u[1]; (1.0) <= u[2] <= pi; sqrt(4.0) >= u[3]; (4.0).sqrt() >= u[4];
            for i in 5..6 { i <= u[i]; }
        }";
    let m = lowered(src).unwrap_or_else(|e| panic!("{e:?}"));
    let inf = f64::INFINITY;
    let pi = std::f64::consts::PI;
    assert_eq!(m.x_bounds, [(-inf, 1.0), (2.0, inf), (3.0, inf), (-inf, 4.0), (5.0, 5.0), (6.0, 7.0), (8.0, 9.0), (5.5, 5.5), (1.0, 1.0)]);
    assert_eq!(m.u_bounds, [(-pi / 4.0, 4.0), (1.5, inf), (1.0, pi), (-inf, 2.0), (-inf, 2.0), (5.0, inf)]);
    // Unbounded components stay unbounded.
    let m = ocp(&format!("{DYN} {OBJ} bounds {{ x <= 1.0; }}"));
    assert_eq!((m.x_bounds[1], m.u_bounds[0]), ((-inf, inf), (-inf, inf)));
}

#[test]
fn bound_rules() {
    let bounds = |rows: &str| format!("{DYN} {OBJ} bounds {{ {rows} }}");
    rejects(&bounds("huber(1.0) x <= 1.0;"), "`huber(k)` marks `mhe!` measurement rows, not bounds");
    rejects(&bounds("angle x <= 1.0;"), "`angle` marks residual and measurement rows, not bounds");
    rejects(&bounds("soft(l1 = 1.0) x <= 1.0;"), "simple bounds are hard");
    rejects(&bounds("next(x) = 1.0;"), "a bound is `lo <= name <= hi;` on a state or control");
    rejects(&bounds("x <= y;"), "on one state or control");
    rejects(&bounds("x;"), "on one state or control");
    rejects(&bounds("x * 2.0 <= 1.0;"), "expected a state or control `x` or `x[i]`");
    rejects(&bounds("x.sin() <= 1.0;"), "expected a state or control `x` or `x[i]`");
    rejects(&bounds("1.0 <= x >= 0.0;"), "(both `<=` or both `>=`)");
    rejects(&bounds("2.0 <= x <= 1.0;"), "empty bound: lower end 2 is above upper end 1");
    rejects(&bounds("p <= 1.0;"), "a parameter is given at run time");
    rejects(&bounds("x <= 1.0; x >= 0.0;"), "bounded twice");
    rejects(&bounds("x <= u;"), "on one state or control");
}

#[test]
fn residual_and_cost_rules() {
    let residual = |rows: &str| format!("{DYN} stage_residual {{ {rows} }}");
    rejects(&residual("soft(l1 = 1.0) x <= 1.0;"), "`soft` belongs to constraints; a residual row");
    rejects(&residual("x <= 1.0;"), "comparisons belong in `path_constraints`");
    rejects(&residual("der(x) = 1.0;"), "belongs in `dynamics`; a residual row");
    rejects(&residual("huber(1.0) x;"), "marks `mhe!` measurement rows, where the estimator reweights them");
    rejects(&residual("x ^ 2.0;"), "`^` is exclusive or");
    rejects(&residual("sq(x < 1.0);"), "a comparison belongs in an `if` condition");
    rejects(&residual("x % 2.0;"), "unsupported operator; expected `+`");
    rejects(&residual("if x == 1.0 { 1.0 } else { 2.0 };"), "expected a comparison `<`, `<=`, `>` or `>=`");
    rejects(&residual("if x { 1.0 } else { 2.0 };"), "expected a comparison `a < b`");
    rejects(&residual("if x < 1.0 { 1.0 };"), "needs an `else` branch");
    rejects(&residual("2.0 * { x; };"), "expected a single expression in braces");
    rejects(&residual("2.0 * {};"), "unsupported expression");
    rejects(&format!("{DYN} terminal_residual {{ u; }}"), "the terminal stage has no control");
    let cost = |rows: &str| format!("{DYN} stage_cost {{ {rows} }}");
    rejects(&cost("angle x;"), "a cost row is a term `c;`");
    rejects(&cost("huber(1.0) x;"), "marks `mhe!` measurement rows; a cost row");
    rejects(&cost("soft(l1 = 1.0) x <= 1.0;"), "`soft` belongs to constraints; a cost row");
    rejects(&cost("x <= 1.0;"), "a cost row is an expression `c;`");
    rejects(&cost("der(x) = 1.0;"), "belongs in `dynamics`; a cost row");
}

#[test]
fn names_rules() {
    rejects(
        &format!("{DYN} stage_residual {{ xx; }}"),
        "unknown name `xx`: expected a state, control, parameter, constant or `let` binding; did you mean `x`?",
    );
    rejects(&format!("{DYN} stage_residual {{ zzzz; }}"), "unknown name `zzzz`");
    let errors = rejects(&format!("{DYN} stage_residual {{ zzzz; }}"), "unknown name");
    assert!(!errors.iter().any(|e| e.contains("did you mean")), "{errors:?}");
    rejects(&format!("{DYN} const c = x; {OBJ}"), "must be a compile-time constant, but `x` is a state");
    rejects(&format!("{DYN} const big = 1e308 * 10.0; {OBJ}"), "must be finite");
    rejects(&format!("{DYN} const c = 1.0, c = [1.0]; {OBJ}"), "`c` is declared twice");
    rejects(&format!("{DYN} const c = 1.0, c = 2.0; {OBJ}"), "`c` is declared twice");
    rejects(&format!("{DYN} const arr = [1.0, 2.0]; stage_residual {{ arr[2] * x; }}"), "index 2 is out of range for `arr`");
    rejects(&format!("{DYN} const arr = [1.0, 2.0]; stage_residual {{ arr[-1] * x; }}"), "index -1 is out of range for `arr`");
    rejects(&format!("{DYN} const arr = [1.0, 2.0]; stage_residual {{ arr * x; }}"), "is a constant array of 2; index it");
    rejects(&format!("{DYN} const c = 1.0; stage_residual {{ c[0] * x; }}"), "`c` is a scalar; only a declared family");
    rejects(&format!("{DYN} stage_residual {{ let a = x; a[0]; }}"), "`a` is a scalar; only a declared family");
    rejects(&format!("{DYN} stage_residual {{ zz[0]; }}"), "unknown name `zz`");
    rejects(&format!("{DYN} stage_residual {{ x[0]; }}"), "is a scalar state, not a family");
    let family = "pub struct T; horizon = 5; state q[2]; control u; dynamics discrete { next(q[0]) = u; next(q[1]) = u; }";
    rejects_src(&format!("{family} stage_residual {{ q[2]; }}"), "index 2 is out of range for `q`, a family of 2");
    rejects_src(&format!("{family} stage_residual {{ q[-1]; }}"), "index -1 is out of range for `q`");
    rejects_src(&format!("{family} stage_residual {{ q; }}"), "is a family of 2 states; index it");
    rejects_src(&format!("{family} stage_residual {{ q[0.5]; }}"), "an index must be an integer, found 0.5");
    rejects_src(
        "pub struct T; horizon = 5; state x, x; control u; dynamics discrete { next(x) = u; } stage_residual { x; }",
        "`x` is declared twice: it is already a state",
    );
    rejects_src(
        "pub struct T; horizon = 5; state sin; control u; dynamics discrete { next(sin) = u; } stage_residual { u; }",
        "is the name of a built-in function",
    );
    for (name, declared) in [("x", "state"), ("c", "constant"), ("arr", "constant array"), ("sin", "function")] {
        let errors =
            rejects(&format!("{DYN} const c = 1.0, arr = [1.0]; stage_residual {{ let {name} = 1.0; x; }}"), "shadows a declared name");
        assert_eq!(errors.len(), 1, "{declared}: {errors:?}");
    }
}

#[test]
fn loops_unroll_within_their_budget() {
    let m = ocp(&format!("{DYN} stage_residual {{ for i in 0..=2 {{ x * i; }} for i in 1..3 {{ u * i; }} }}"));
    let [x, _, u, _] = AT;
    assert_close(&eval(&m, &m.stage_residual.values), &[0.0, x, 2.0 * x, u, 2.0 * u], 1e-15);
    // Exactly the budget, in one loop or nested.
    ocp(&format!("{DYN} {OBJ} path_constraints {{ for i in 0..100000 {{ }} }}"));
    ocp(&format!("{DYN} {OBJ} path_constraints {{ for i in 5..100005 {{ }} }}"));
    ocp(&format!("{DYN} {OBJ} path_constraints {{ for i in 0..100 {{ for j in 0..999 {{ }} }} }}"));
    rejects(&format!("{DYN} {OBJ} path_constraints {{ for i in 0..100001 {{ }} }}"), "a loop of more than 100000 iterations");
    rejects(&format!("{DYN} {OBJ} path_constraints {{ for i in 0..=100000 {{ }} }}"), "a loop of more than 100000 iterations");
    let errors = rejects(
        &format!("{DYN} {OBJ} path_constraints {{ for i in 0..1000 {{ for j in 0..1000 {{ }} }} }}"),
        "unrolls more than 100000 loop iterations in all",
    );
    assert_eq!(errors.len(), 1, "reported once: {errors:?}");
    // The iteration that reaches the budget is unrolled; the one past it
    // is reported, also when it is a loop's first.
    let m = ocp(&format!("{DYN} {OBJ} path_constraints {{ for i in 0..99999 {{ }} for j in 0..1 {{ x <= 1.0; }} }}"));
    assert_eq!(m.path.len(), 1);
    rejects(&format!("{DYN} {OBJ} path_constraints {{ for i in 0..99999 {{ }} for j in 0..2 {{ }} }}"), "unrolls more than 100000");
}

#[test]
fn items_rules() {
    rejects(&format!("{DYN} {OBJ} horizon = 6;"), "`horizon` is given twice");
    rejects(&format!("{DYN} {OBJ} stage_residual {{ y; }}"), "`stage_residual` is given twice");
    rejects(&format!("{DYN} {OBJ} {DYN}"), "`dynamics` is given twice");
    rejects(OBJ, "the problem has no `dynamics`");
    rejects(DYN, "the problem has no objective");
    rejects(&format!("{DYN} stage_residual {{ }}"), "the problem has no objective");
    rejects(&format!("{DYN} stage_residual(with_terminal) {{ x; }}"), "unknown option `with_terminal` of `stage_residual`; it takes none");
    rejects(
        &format!("{DYN} {OBJ} path_constraints(everywhere) {{ x <= 1.0; }}"),
        "unknown option `everywhere` of `path_constraints`; expected `with_terminal`",
    );
    rejects_src("pub struct T; horizon = 5; control u; dynamics discrete { } stage_residual { u; }", "declares no state");
    rejects_src(&format!("pub struct T; state x, y; control u; param p; {DYN} {OBJ}"), "the problem has no horizon");
    for h in ["0", "-1", "2.5", "n"] {
        rejects_src(
            &format!("pub struct T; const n = 3; horizon = {h}; state x, y; control u; param p; {DYN} {OBJ}"),
            "the horizon must be a positive integer literal",
        );
    }
    let m = lowered(&format!("pub struct T; horizon = 1; state x, y; control u; param p; {DYN} {OBJ}")).unwrap_or_else(|e| panic!("{e:?}"));
    assert_eq!(m.horizon, 1);
}

#[test]
fn family_lengths_are_checked() {
    let m = ocp(&format!("param q[10000]; {DYN} stage_residual {{ x * q[9999]; }}"));
    assert_eq!(m.np(), 10001);
    assert_eq!(m.param_names[10000], "q[9999]");
    rejects(&format!("param q[10001]; {DYN} {OBJ}"), "a family holds at most 10000 scalars, found 10001");
    rejects(&format!("param q[0]; {DYN} {OBJ}"), "a family needs a positive length, found 0");
    rejects(&format!("param q[-2]; {DYN} {OBJ}"), "a family needs a positive length, found -2");
    rejects(&format!("param q[2.5]; {DYN} {OBJ}"), "a family's length must be an integer, found 2.5");
    rejects(&format!("param q[1e15]; {DYN} {OBJ}"), "a family's length must be an integer, found 1000000000000000");
}

#[test]
fn the_node_budget_is_reached_then_passed() {
    let mut l = Lowerer::new(3);
    let mut nodes = vec![l.g.var(0)];
    while l.g.len() < 3 {
        let last = *nodes.last().unwrap();
        nodes.push(l.g.unary(crate::sym::Op1::Sin, last));
    }
    assert!(!l.over_budget(), "{} nodes in a budget of 3", l.g.len());
    l.g.unary(crate::sym::Op1::Cos, nodes[0]);
    assert!(l.over_budget());
}

#[test]
fn hessians_past_the_budget_are_dropped_and_the_model_stays() {
    let src = format!(
        "{HEAD} dynamics discrete {{ next(x) = x * sin(u); next(y) = y * y * u; }} stage_residual {{ x * y; }} terminal_residual {{ sin(x) * y; }}"
    );
    let problem: Problem = syn::parse_str(&src).unwrap();
    let whole = lower_within(&problem, MAX_NODES).unwrap_or_else(|e| panic!("{e}"));
    assert!(whole.hessians.is_some());
    // The terminal Hessian is built last: a budget of exactly the nodes
    // with it keeps it, one fewer drops it and the nodes it built.
    let total = whole.graph.len();
    let exact = lower_within(&problem, total).unwrap_or_else(|e| panic!("{e}"));
    assert!(exact.hessians.is_some());
    let short = lower_within(&problem, total - 1).unwrap_or_else(|e| panic!("{e}"));
    assert!(short.hessians.is_none(), "without the terminal Hessian the stage one is of no use");
    assert!(short.graph.len() < total);
    assert_close(&eval(&short, &short.dynamics.values), &eval(&whole, &whole.dynamics.values), 0.0);
    let errors = match lower_within(&problem, 10) {
        Ok(_) => panic!("accepted in 10 nodes"),
        Err(e) => e.to_string(),
    };
    assert!(errors.contains("build more than 10 nodes"), "{errors}");
}
