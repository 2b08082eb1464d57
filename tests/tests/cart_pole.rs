//! A cart-pole swing-up from the hanging position, declared from the
//! README alone, from the naive guess (every state hanging, zero force),
//! against IPOPT's solution of the same problem
//! (references/cart_pole.py writes references/cart_pole.json).

use ocp_macros::ocp;
use ocp_runtime::{Globalization, RiccatiSettings, RtiSolver, SolverSettings};

ocp! {
    /// A pole on a cart, upright at theta = 0; the force on the cart.
    pub struct CartPole;
    horizon = 40;
    const mc = 1.0, mp = 0.1, l = 0.8, g = 9.81;
    state p, theta, v, omega;
    control force;
    dynamics ode(rk4, dt = 0.05, steps = 2) {
        let s = sin(theta);
        let c = cos(theta);
        let den = mc + mp - mp * c * c;
        der(p) = v;
        der(theta) = omega;
        der(v) = (-mp * l * s * omega * omega + mp * g * c * s + force) / den;
        der(omega) = (-mp * l * c * s * omega * omega + force * c + (mc + mp) * g * s) / (l * den);
    }
    stage_residual { p; theta; v; omega; force; }
    terminal_residual { p; theta; v; omega; }
    bounds { -20.0 <= force <= 20.0; }
}

const X0: [f64; 4] = [0.0, std::f64::consts::PI, 0.0, 0.0];

fn reference_objective() -> f64 {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../references/cart_pole.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["objective"].as_f64().unwrap()
}

fn solve(globalization: Globalization, lm: f64) -> (ocp_runtime::SolveReport, f64) {
    // lm: a Levenberg-Marquardt term, 0 here.
    let settings = SolverSettings::default()
        .qp(RiccatiSettings::default().tolerance(1e-10))
        .globalization(globalization)
        .levenberg_marquardt(lm)
        .max_iterations(1000)
        .kkt_tolerance(1e-8);
    let mut s = RtiSolver::<CartPole>::new(settings).unwrap();
    s.set_weights_diagonal(&[10.0, 10.0, 0.1, 0.1, 0.01]).unwrap();
    s.set_terminal_weight_diagonal(&[100.0, 100.0, 10.0, 10.0]).unwrap();
    for k in 0..=s.horizon() {
        s.set_state_guess(k, &X0).unwrap();
    }
    let report = s.solve(&X0).unwrap();
    (report, s.objective().unwrap())
}

#[test]
fn full_steps_and_the_merit_line_search_swing_the_pole_up_to_ipopts_optimum() {
    // IPOPT: 66 iterations, objective 1261.77287. Gauss-Newton reaches the
    // same optimum both ways here; the merit line search takes more
    // iterations (its penalty cuts steps that full steps take).
    let ipopt = reference_objective();
    for (name, g) in [("full steps", Globalization::FullStep), ("merit", Globalization::MeritLineSearch)] {
        let (report, objective) = solve(g, 0.0);
        eprintln!("{name}: {report:?}, objective {objective} (IPOPT {ipopt})");
        assert!(report.converged, "{name}: {report:?}");
        assert!((objective - ipopt).abs() < 1e-6 * ipopt, "{name}: {objective} against IPOPT's {ipopt}");
    }
}
