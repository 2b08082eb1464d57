//! Shared set-up of the RTI benchmarks: solvers for the thesis's problems,
//! configured as in their scenarios and warmed up along a closed loop.

use generated_examples::models::unicycle::s5_weights;
use generated_examples::scenarios::loop6::stacked_weights;
use generated_examples::models::{AerialMpcS1, AerialMpcS2, UnicycleQuartic};
use ocp_runtime::{OcpModel, QpForm, QpSolverKind, RtiSolver, SolverSettings};
use std::f64::consts::FRAC_PI_2;

/// The QP paths: (label, form, solver).
pub const PATHS: [(&str, QpForm, QpSolverKind); 3] = [
    ("condensed-clarabel", QpForm::Condensed, QpSolverKind::Clarabel),
    ("sparse-clarabel", QpForm::Sparse, QpSolverKind::Clarabel),
    ("sparse-riccati", QpForm::Sparse, QpSolverKind::RiccatiIpm),
];

/// S1/S2 initial state (x[0..3], y[0..3], z[0..3], theta[0..3]).
pub const S1_X0: [f64; 12] = [5.0, 1.0, 1.0, -1.0, -2.5, 2.5, 0.0, 0.0, 1.0, FRAC_PI_2, 0.0, -FRAC_PI_2];
/// The observing robot's speeds in S1 case 1.
pub const S1_P: [f64; 5] = [0.1, 0.0, 0.0, 0.0, 0.0];

fn aerial_weights<M: OcpModel>(s: &mut RtiSolver<M>) {
    let (w, wn) = stacked_weights(3, true);
    s.set_weights_diagonal(&w).unwrap();
    s.set_terminal_weight_diagonal(&wn).unwrap();
    // A reference near the S1 circles' centres.
    let mut y = vec![4.0, 2.0, 2.0, 1.5, 0.5, 2.0, 0.5, 0.5, 0.5, 0.0, 0.0, 0.0];
    y.extend([0.0; 9]);
    for k in 0..s.horizon() {
        s.set_reference(k, &y).unwrap();
    }
    s.set_terminal_reference(&y[..12]).unwrap();
}

/// A solver for `M` on the given path, warmed up by `warm` closed-loop
/// steps; returns it with the current plant state.
fn warmed<M: OcpModel>(
    form: QpForm,
    kind: QpSolverKind,
    x0: &[f64],
    p: &[f64],
    configure: impl Fn(&mut RtiSolver<M>),
    warm: usize,
) -> (RtiSolver<M>, Vec<f64>) {
    let mut s = RtiSolver::<M>::new(SolverSettings::default().qp_form(form).qp_solver(kind)).unwrap();
    s.set_parameters_all(p).unwrap();
    configure(&mut s);
    s.initialize_by_simulation(x0, &vec![0.0; M::NU]).unwrap();
    let mut x = x0.to_vec();
    let mut next = vec![0.0; M::NX];
    for _ in 0..warm {
        s.prepare().unwrap();
        s.feedback(&x).unwrap();
        M::dynamics(&x, s.control(), p, &mut next).unwrap();
        x.copy_from_slice(&next);
        s.shift();
    }
    (s, x)
}

/// S1's MPC (N = 20) after 10 closed-loop steps.
pub fn s1(form: QpForm, kind: QpSolverKind) -> (RtiSolver<AerialMpcS1>, Vec<f64>) {
    warmed::<AerialMpcS1>(form, kind, &S1_X0, &S1_P, aerial_weights, 10)
}

/// S2's MPC (N = 30) after 10 closed-loop steps.
pub fn s2(form: QpForm, kind: QpSolverKind) -> (RtiSolver<AerialMpcS2>, Vec<f64>) {
    warmed::<AerialMpcS2>(form, kind, &S1_X0, &S1_P, aerial_weights, 10)
}

/// S5's quartic MPC (N = 37) after 10 closed-loop steps from (0, 0.1, 0).
pub fn s5(form: QpForm, kind: QpSolverKind) -> (RtiSolver<UnicycleQuartic>, Vec<f64>) {
    warmed::<UnicycleQuartic>(
        form,
        kind,
        &[0.0, 0.1, 0.0],
        &[],
        |s| {
            s.set_weights_diagonal(&s5_weights()).unwrap();
            s.initialize_by_simulation(&[0.0, 0.1, 0.0], &[0.01, 0.01]).unwrap();
        },
        10,
    )
}
