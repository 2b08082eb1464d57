//! S7's relaxed OCP (the exact penalty on the squircle rows, l1 = 1e4)
//! against IPOPT (references/s7_relaxed.py): two robot-steps of the N = 9
//! runs that the SQP once left short of its tolerance after 100
//! iterations, each solved alone from the guess the run gave it. The
//! first crept while Convexify's check left its soft rows free; the second
//! took steps of negative curvature off the rows the check held.

use generated_examples::gallery::reference;
use generated_examples::models::grid_robot::S7_WEIGHTS;
use generated_examples::models::GridRobotRelaxed;
use generated_examples::scenarios::s7::robot_settings;
use ocp_runtime::RtiSolver;

/// One dumped robot-step: the measured state, the stage parameters
/// (target, inflated side, the others' cell centres) and the run's guess.
struct Case {
    name: String,
    x0: Vec<f64>,
    params: Vec<Vec<f64>>,
    guess_x: Vec<Vec<f64>>,
    guess_u: Vec<Vec<f64>>,
}

fn cases() -> Vec<Case> {
    let path = format!("{}/../references/s7_relaxed_cases.json", env!("CARGO_MANIFEST_DIR"));
    let all: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).expect("the cases")).expect("JSON");
    let vector =
        |v: &serde_json::Value| -> Vec<f64> { v.as_array().expect("a row").iter().map(|e| e.as_f64().expect("a number")).collect() };
    let rows = |v: &serde_json::Value| -> Vec<Vec<f64>> { v.as_array().expect("a table").iter().map(vector).collect() };
    all["cases"]
        .as_array()
        .expect("cases")
        .iter()
        .map(|c| Case {
            name: c["dump"].as_str().expect("a name").trim_end_matches(".json").to_string(),
            x0: vector(&c["x0"]),
            params: rows(&c["params"]),
            guess_x: rows(&c["guess_x"]),
            guess_u: rows(&c["guess_u"]),
        })
        .collect()
}

#[test]
fn the_relaxed_ocp_converges_to_ipopts_solution_from_the_runs_guess() {
    for case in cases() {
        let ipopt = reference("s7_relaxed", Some(&case.name));
        let mut solver = RtiSolver::<GridRobotRelaxed>::new(robot_settings(9, 100)).unwrap();
        solver.set_weights_diagonal(&S7_WEIGHTS).unwrap();
        for (k, p) in case.params.iter().enumerate() {
            solver.set_parameters(k, p).unwrap();
            solver.set_state_guess(k, &case.guess_x[k]).unwrap();
        }
        for (k, u) in case.guess_u.iter().enumerate() {
            solver.set_control_guess(k, u).unwrap();
        }
        let r = solver.solve(&case.x0).unwrap();
        assert!(r.converged && r.last.step_taken, "{}: {r:?}", case.name);
        // IPOPT's slacks end at zero (below 1e-12), so its objective is the cost.
        let objective = solver.objective().unwrap();
        assert!((objective - ipopt.objective).abs() <= 1e-8 * ipopt.objective, "{}: {objective} against {}", case.name, ipopt.objective);
        let gap = ipopt.largest_gap(&solver);
        // The quartic terms are flat where they vanish: a gradient of 1e-8
        // fixes a term like (theta - theta_r)^4 only to (1e-8 / 4)^(1/3),
        // about 1.4e-3, while the objectives agree to 1e-8.
        assert!(gap <= 1e-2, "{}: {gap} from IPOPT's trajectories", case.name);
    }
}
