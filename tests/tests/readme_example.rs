//! The README's example, compiled and run: it must reach its reference
//! and keep out of the disc (to the soft constraint's tolerance).

use ocp_runtime::{ocp, OcpModel, RtiSolver, SolverSettings};

ocp! {
    /// A unicycle tracking a reference, with a soft keep-out disc.
    pub struct Unicycle;
    horizon = 30;
    const delta = 0.1, r_obs = 0.5;
    state x, y, theta;
    control v, w;
    param ox, oy;                       // obstacle position, set at run time
    dynamics ode(rk4, dt = delta, steps = 2) {
        der(x) = v * cos(theta);
        der(y) = v * sin(theta);
        der(theta) = w;
    }
    stage_residual { x; y; theta; v; w; }   // weighted against references at run time
    terminal_residual { x; y; theta; }
    bounds {
        -0.6 <= v <= 0.6;
        -PI / 4.0 <= w <= PI / 4.0;
    }
    path_constraints(with_terminal) {
        soft(l1 = 1e3, l2 = 1e2) sq(x - ox) + sq(y - oy) >= sq(r_obs);
    }
}

fn readme_main() -> Result<([f64; 3], f64), Box<dyn std::error::Error>> {
    let mut mpc = RtiSolver::<Unicycle>::new(SolverSettings::default())?;
    mpc.set_weights_diagonal(&[10.0, 10.0, 0.1, 1.0, 1.0])?;
    mpc.set_terminal_weight_diagonal(&[50.0, 50.0, 0.5])?;
    mpc.set_parameters_all(&[1.0, 0.2])?;
    for k in 0..mpc.horizon() {
        mpc.set_reference(k, &[2.0, 0.0, 0.0, 0.0, 0.0])?;
    }
    mpc.set_terminal_reference(&[2.0, 0.0, 0.0])?;
    let mut x = [0.0, 0.0, 0.0];
    let mut clearance = f64::INFINITY;
    for _ in 0..50 {
        mpc.prepare()?; // before the new state arrives
        let report = mpc.feedback(&x)?; // insert it, solve the QP
        if !report.step_taken {
            eprintln!("QP {:?}: applying the shifted previous plan", report.qp_status);
        }
        let mut next = [0.0; 3];
        Unicycle::dynamics(&x, mpc.control(), &[1.0, 0.2], &mut next)?; // the plant
        x = next;
        clearance = clearance.min(((x[0] - 1.0).powi(2) + (x[1] - 0.2).powi(2)).sqrt());
        mpc.shift();
    }
    println!("final state {x:?}, closest approach to the disc centre {clearance:.3}");
    Ok((x, clearance))
}

#[test]
fn readme_example_runs_and_tracks() {
    let (x, clearance) = readme_main().unwrap();
    let dist_to_goal = ((x[0] - 2.0).powi(2) + x[1].powi(2)).sqrt();
    assert!(dist_to_goal < 0.1, "final state {x:?}");
    assert!(clearance > 0.5 - 0.02, "came within {clearance} of the centre of a disc of radius 0.5");
}

/// The README's advanced-step lines in the same loop: the QP solved at the
/// predicted state, the feedback a tangent step; the plant is the model, so
/// the prediction is exact and the loop does what the plain one does.
#[test]
fn readme_advanced_step_runs() -> Result<(), Box<dyn std::error::Error>> {
    let mut mpc = RtiSolver::<Unicycle>::new(SolverSettings::default())?;
    mpc.set_weights_diagonal(&[10.0, 10.0, 0.1, 1.0, 1.0])?;
    mpc.set_terminal_weight_diagonal(&[50.0, 50.0, 0.5])?;
    let p = [1.0, 0.2];
    mpc.set_parameters_all(&p)?;
    for k in 0..mpc.horizon() {
        mpc.set_reference(k, &[2.0, 0.0, 0.0, 0.0, 0.0])?;
    }
    mpc.set_terminal_reference(&[2.0, 0.0, 0.0])?;
    let mut x = [0.0, 0.0, 0.0];
    let mut predicted = x;
    let mut clearance = f64::INFINITY;
    for _ in 0..50 {
        mpc.prepare_advanced(&predicted)?;
        let report = mpc.feedback(&x)?;
        assert!(report.step_taken, "{report:?}");
        Unicycle::dynamics(&x, mpc.control(), &p, &mut predicted)?;
        let mut next = [0.0; 3];
        Unicycle::dynamics(&x, mpc.control(), &p, &mut next)?; // the plant
        x = next;
        clearance = clearance.min(((x[0] - 1.0).powi(2) + (x[1] - 0.2).powi(2)).sqrt());
        mpc.shift();
    }
    assert!((x[0] - 2.0).abs() < 0.05 && x[1].abs() < 0.05, "final state {x:?}");
    assert!(clearance > 0.5 - 0.02, "clearance {clearance}");
    Ok(())
}
