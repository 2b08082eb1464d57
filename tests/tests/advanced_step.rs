//! The advanced-step split (`RtiSolver::prepare_advanced`): the QP solved at
//! a predicted state in the preparation, the feedback its tangent step to
//! the measured state. Checked against the QP solved at the measured state
//! with the same linearization, on S1 with the collision rows active.

use generated_examples::models::AerialMpcS1;
use generated_examples::scenarios::chapter6::stacked_weights;
use ocp_runtime::{ClarabelSettings, OcpModel, RiccatiSettings, RtiSolver, SolverError, SolverSettings};

const X0: [f64; 12] = [5.0, 1.0, 1.0, -1.0, -2.5, 2.5, 0.0, 0.0, 1.0, 1.57, 0.0, -1.57];
const P: [f64; 5] = [0.1, 0.0, 0.0, 0.0, 0.0];

/// S1 with references through the other robots (the collision rows bind).
fn solver(settings: SolverSettings) -> RtiSolver<AerialMpcS1> {
    let mut s = RtiSolver::<AerialMpcS1>::new(settings).unwrap();
    let (w, wn) = stacked_weights(3, true);
    s.set_weights_diagonal(&w).unwrap();
    s.set_terminal_weight_diagonal(&wn).unwrap();
    let mut y =
        if std::env::var("FREE").is_ok() { X0.to_vec() } else { vec![1.0, 5.0, 1.0, -2.5, -1.0, 2.5, 0.5, 0.5, 0.5, 0.0, 0.0, 0.0] };
    y.extend([0.0; 9]);
    for k in 0..s.horizon() {
        s.set_reference(k, &y).unwrap();
    }
    s.set_terminal_reference(&y[..12]).unwrap();
    s.set_parameters_all(&P).unwrap();
    s.initialize_by_simulation(&X0, &[0.0; 9]).unwrap();
    s
}

/// `steps` RTI steps in closed loop with the Euler plant; the next state.
fn run(s: &mut RtiSolver<AerialMpcS1>, steps: usize) -> Vec<f64> {
    let mut x = X0.to_vec();
    let mut next = vec![0.0; 12];
    for _ in 0..steps {
        s.prepare().unwrap();
        assert!(s.feedback(&x).unwrap().step_taken);
        AerialMpcS1::dynamics(&x, s.control(), &P, &mut next).unwrap();
        x.copy_from_slice(&next);
        s.shift();
    }
    x
}

/// Controls and states of `s` after a feedback from `x0`, prepared the
/// advanced way at `predicted` or the usual way with the same guess.
fn step_from(mut s: RtiSolver<AerialMpcS1>, predicted: &[f64], x0: &[f64], advanced: bool) -> (Vec<f64>, Vec<f64>) {
    if advanced {
        s.prepare_advanced(predicted).unwrap();
    } else {
        s.set_state_guess(0, predicted).unwrap();
        s.prepare().unwrap();
    }
    let r = s.feedback(x0).unwrap();
    assert!(r.step_taken && r.softened(), "the collision rows should bind here: {r:?}");
    (s.controls().iter().copied().collect(), s.states().iter().copied().collect())
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).fold(0.0f64, |m, (p, q)| m.max((p - q).abs()))
}

/// For a small prediction error the QP's solution is affine in the initial
/// state (its active set does not change), so the tangent step is the QP
/// solved at the measured state, to the QP's tolerance; ignoring the error (taking
/// the solution at the prediction) is off by the error's own order.
#[test]
fn tangent_step_equals_the_qp_at_the_measured_state() {
    // The defaults (tolerance 1e-6): at 1e-10 the last iteration's
    // factorization, one step before the solution, leaves 2.2e-6 at 1e-3.
    let settings = SolverSettings::default();
    // At 1e-2 the active set changes: the QP's solution moves by 0.31 and
    // neither the tangent nor the prediction's solution follows it.
    for scale in [1e-4, 1e-3] {
        let make = || {
            let mut s = solver(settings.clone());
            let predicted = run(&mut s, 8);
            (s, predicted)
        };
        let (s, predicted) = make();
        let measured: Vec<f64> = predicted.iter().enumerate().map(|(i, v)| v + scale * ((i + 1) as f64).sin()).collect();
        let (u_tangent, x_tangent) = step_from(s, &predicted, &measured, true);
        let (u_full, x_full) = step_from(make().0, &predicted, &measured, false);
        let (u_pred, _) = step_from(make().0, &predicted, &predicted, true);
        let (du, dx, d0) = (max_diff(&u_tangent, &u_full), max_diff(&x_tangent, &x_full), max_diff(&u_pred, &u_full));
        println!("scale {scale}: tangent du {du:.2e}, dx {dx:.2e}; solution at the prediction du {d0:.2e}");
        // Measured: 2.4e-8 / 2.3e-8 against 3.2e-3 / 3.2e-2.
        assert!(du < 1e-4 * d0 && dx < 1e-4 * d0, "scale {scale}: tangent {du:.2e} / {dx:.2e}, prediction {d0:.2e}");
    }
}

/// A change of data after the advanced preparation (here a reference)
/// makes the feedback prepare and solve as usual: its step is the usual one.
#[test]
fn changed_data_falls_back_to_the_usual_feedback() {
    let settings = SolverSettings::default().qp(RiccatiSettings::default().tolerance(1e-10));
    let mut s = solver(settings.clone());
    let predicted = run(&mut s, 8);
    let measured: Vec<f64> = predicted.iter().map(|v| v + 1e-3).collect();
    s.prepare_advanced(&predicted).unwrap();
    let y: Vec<f64> = (0..21).map(|i| if i < 12 { X0[i] } else { 0.0 }).collect();
    s.set_reference(3, &y).unwrap();
    let r = s.feedback(&measured).unwrap();

    let mut usual = solver(settings);
    run(&mut usual, 8);
    usual.set_state_guess(0, &predicted).unwrap();
    usual.set_reference(3, &y).unwrap();
    usual.prepare().unwrap();
    let ru = usual.feedback(&measured).unwrap();
    assert!(r.step_taken && ru.step_taken && r.qp_iterations > 0, "{r:?} {ru:?}");
    let u: Vec<f64> = s.controls().iter().copied().collect();
    let uu: Vec<f64> = usual.controls().iter().copied().collect();
    // Both solved to 1e-10, from different warm starts.
    assert!(max_diff(&u, &uu) < 1e-6, "{:.2e}", max_diff(&u, &uu));
}

/// Refused where it cannot work, and for bad input; a refused call changes
/// nothing and the next step still works.
#[test]
fn bad_input_and_other_back_ends_are_refused() {
    let mut s = solver(SolverSettings::default());
    let x = run(&mut s, 2);
    let mut nan = x.clone();
    nan[4] = f64::NAN;
    assert!(matches!(s.prepare_advanced(&nan), Err(SolverError::NonFinite { index: 4, .. })));
    assert!(matches!(s.prepare_advanced(&x[..11]), Err(SolverError::Dimension { expected: 12, found: 11, .. })));
    s.prepare_advanced(&x).unwrap();
    let r = s.feedback(&x).unwrap();
    assert!(r.step_taken, "{r:?}");

    let mut c = solver(SolverSettings::default().qp(ClarabelSettings::sparse()));
    assert!(matches!(c.prepare_advanced(&X0), Err(SolverError::Settings(_))));
    let mut e = RtiSolver::<AerialMpcS1>::new(SolverSettings::default().free_initial_state(true)).unwrap();
    assert!(matches!(e.prepare_advanced(&X0), Err(SolverError::Settings(_))));
}
