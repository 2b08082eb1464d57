//! Property tests of the runtime's public API: seeded random sequences of
//! calls with random lengths and values (NaN, infinities, zeros, huge and
//! tiny numbers among ordinary ones). Every call returns a typed error or a
//! result; no call panics; an accepted feedback's control is finite; and
//! after the sequence, sane input and a re-initialization give a working
//! solver again.

use generated_examples::models::grid_robot::stage_parameters;
use generated_examples::models::relative::{input_weights, measurement_weights};
use generated_examples::models::{GridRobot, RelativeMhe30Robust, UnicycleQuartic};
use ocp_runtime::{ClarabelSettings, Mhe, MheSettings, OcpModel, QpSettings, RiccatiSettings, RtiSolver, SolverSettings};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

/// Feedback calls accepted, of them steps taken, and refused.
static ACCEPTED: AtomicUsize = AtomicUsize::new(0);
static TAKEN: AtomicUsize = AtomicUsize::new(0);
static REFUSED: AtomicUsize = AtomicUsize::new(0);

/// Sequences per solver path and steps per sequence (`API_PROPERTY_RUNS` to change).
fn runs() -> usize {
    std::env::var("API_PROPERTY_RUNS").ok().and_then(|v| v.parse().ok()).unwrap_or(40)
}
const STEPS: usize = 25;

fn value(rng: &mut StdRng) -> f64 {
    match rng.gen_range(0..12) {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => f64::NEG_INFINITY,
        3 => 0.0,
        4 => 1e300 * if rng.gen() { 1.0 } else { -1.0 },
        5 => 1e-300,
        6 => f64::MIN_POSITIVE,
        _ => rng.gen_range(-3.0..3.0),
    }
}

/// A vector of the expected length most of the time, of a wrong one sometimes.
fn vector(rng: &mut StdRng, len: usize, sane: bool) -> Vec<f64> {
    let n = if rng.gen_bool(0.85) { len } else { rng.gen_range(0..len + 3) };
    (0..n).map(|_| if sane { rng.gen_range(-1.0..1.0) } else { value(rng) }).collect()
}

fn stage(rng: &mut StdRng, n: usize) -> usize {
    if rng.gen_bool(0.9) {
        rng.gen_range(0..=n)
    } else {
        rng.gen_range(0..3 * n + 3)
    }
}

/// One random call on the solver; returns its name for the failure message.
fn random_call<M: OcpModel>(s: &mut RtiSolver<M>, rng: &mut StdRng, sane_params: &[f64]) -> String {
    let n = s.horizon();
    let wild = rng.gen_bool(0.5);
    match rng.gen_range(0..13) {
        0 => {
            let (k, y) = (stage(rng, n), vector(rng, M::NY, !wild));
            let _ = s.set_reference(k, &y);
            format!("set_reference({k}, {y:?})")
        }
        1 => {
            let w: Vec<f64> = vector(rng, M::NY, !wild).iter().map(|v| v.abs()).collect();
            let _ = s.set_weights_diagonal(&w);
            format!("set_weights_diagonal({w:?})")
        }
        2 => {
            let (k, p) = (stage(rng, n), if wild { vector(rng, M::NP, false) } else { sane_params.to_vec() });
            let _ = s.set_parameters(k, &p);
            format!("set_parameters({k}, {p:?})")
        }
        3 => {
            let (k, x) = (stage(rng, n), vector(rng, M::NX, !wild));
            let _ = s.set_state_guess(k, &x);
            format!("set_state_guess({k}, {x:?})")
        }
        4 => {
            let (k, u) = (stage(rng, n), vector(rng, M::NU, !wild));
            let _ = s.set_control_guess(k, &u);
            format!("set_control_guess({k}, {u:?})")
        }
        5 => {
            let _ = s.prepare();
            "prepare()".into()
        }
        6 => {
            s.shift();
            "shift()".into()
        }
        7 => {
            let _ = s.objective();
            "objective()".into()
        }
        8 => {
            let w = vector(rng, M::NY * M::NY, !wild);
            let _ = s.set_weight(stage(rng, n), &w);
            format!("set_weight(.., {} values)", w.len())
        }
        9 => {
            // Refused on the clarabel path; on the Riccati path the next
            // feedback takes the tangent step.
            let x = vector(rng, M::NX, !wild);
            let _ = s.prepare_advanced(&x);
            format!("prepare_advanced({x:?})")
        }
        _ => {
            let x0 = vector(rng, M::NX, !wild);
            let before: Vec<f64> = s.control().to_vec();
            let result = s.feedback(&x0);
            if result.is_err() {
                REFUSED.fetch_add(1, Relaxed);
            }
            if let Ok(r) = result {
                ACCEPTED.fetch_add(1, Relaxed);
                TAKEN.fetch_add(r.step_taken as usize, Relaxed);
                let u = s.control();
                assert!(u.iter().all(|v| v.is_finite()), "feedback({x0:?}) accepted, control {u:?}, report {r:?}");
                if !r.step_taken {
                    assert_eq!(u, &before[..], "a step not taken must leave the fallback control");
                }
            }
            format!("feedback({x0:?})")
        }
    }
}

fn check_solver<M: OcpModel>(name: &str, x0: &[f64], params: &[f64], weights: &[f64], seed: u64) {
    for qp in [QpSettings::from(RiccatiSettings::default()), ClarabelSettings::condensed().into()] {
        let settings = SolverSettings::default().qp(qp.clone());
        for run in 0..runs() {
            let mut rng = StdRng::seed_from_u64(seed ^ (run as u64) << 8);
            let mut s = RtiSolver::<M>::new(settings.clone()).unwrap();
            s.set_weights_diagonal(weights).unwrap();
            if M::NP > 0 {
                s.set_parameters_all(params).unwrap();
            }
            let mut log = Vec::new();
            for _ in 0..STEPS {
                let outcome = catch_unwind(AssertUnwindSafe(|| random_call(&mut s, &mut rng, params)));
                match outcome {
                    Ok(call) => log.push(call),
                    Err(e) => panic!("{name} {qp:?} run {run}: a call panicked after {log:#?}: {e:?}"),
                }
            }
            // Recovery: sane references, weights, parameters and guesses.
            for k in 0..s.horizon() {
                s.set_reference(k, &vec![0.0; M::NY]).unwrap();
            }
            s.set_weights_diagonal(weights).unwrap();
            if M::NP > 0 {
                s.set_parameters_all(params).unwrap();
            }
            s.initialize_by_simulation(x0, &vec![0.0; M::NU]).unwrap();
            let r = s.feedback(x0).unwrap_or_else(|e| panic!("{name} run {run}: recovery failed with {e:?} after {log:#?}"));
            assert!(r.step_taken && r.qp_status.is_usable(), "{name} {qp:?} run {run}: no recovery, {r:?} after {log:#?}");
            assert!(s.control().iter().all(|v| v.is_finite()));
        }
    }
    let (a, t, r) = (ACCEPTED.load(Relaxed), TAKEN.load(Relaxed), REFUSED.load(Relaxed));
    eprintln!("{name}: feedback calls so far: {a} accepted ({t} steps taken), {r} refused");
    // The sequences must reach both outcomes, or they test nothing.
    assert!(a > 0 && t > 0 && r > 0 && t < a, "{a} accepted, {t} taken, {r} refused");
}

#[test]
fn random_calls_on_the_unicycle_solver_never_panic_or_corrupt() {
    check_solver::<UnicycleQuartic>("unicycle", &[0.0, 0.1, 0.0], &[], &[1.0, 5.0, 0.1, 0.125, 0.0125], 11);
}

#[test]
fn random_calls_on_a_parametric_solver_never_panic_or_corrupt() {
    let p = stage_parameters(&[-4.5, -4.5, 3.0], 1.85, &[[-1.0, 4.0], [3.0, 3.0], [4.0, -4.0]]);
    check_solver::<GridRobot>("grid robot", &[4.5, 4.5, -2.36], &p, &[1.0, 25.0, 1.0, 0.2, 0.2], 12);
}

#[test]
fn random_readings_into_the_mhe_never_panic_or_corrupt() {
    for run in 0..runs() {
        let mut rng = StdRng::seed_from_u64(13 + run as u64);
        let mut mhe =
            Mhe::<RelativeMhe30Robust>::new(MheSettings::default(), &measurement_weights(0.0167, 0.0175), &input_weights()).unwrap();
        let mut log = Vec::new();
        for _ in 0..60 {
            let wild = rng.gen_bool(0.3);
            let y: Option<Vec<f64>> =
                rng.gen_bool(0.9).then(|| if wild { vector(&mut rng, 3, false) } else { vec![4.0 + rng.gen_range(-0.1..0.1), 0.2, 0.1] });
            let u: Option<Vec<f64>> =
                rng.gen_bool(0.9).then(|| if wild { vector(&mut rng, 6, false) } else { vec![0.3, 0.0, 0.1, 0.1, 0.0, 0.0] });
            let mut before = mhe.estimate().to_vec();
            // Half the time the split update; a refused second half changes
            // nothing of what the first half left (and stays pending, which
            // the next update drops).
            let split = rng.gen_bool(0.5);
            let outcome = catch_unwind(AssertUnwindSafe(|| {
                if split {
                    mhe.prepare_update(u.as_deref())?;
                    before = mhe.estimate().to_vec();
                    mhe.finish_update(y.as_deref())
                } else {
                    mhe.update(y.as_deref(), u.as_deref())
                }
            }));
            log.push(format!("{}({y:?}, {u:?})", if split { "split update" } else { "update" }));
            match outcome {
                Err(e) => panic!("run {run}: update panicked after {log:#?}: {e:?}"),
                Ok(Err(_)) => assert_eq!(mhe.estimate(), &before[..], "a refused reading changed the estimate"),
                Ok(Ok(_)) => {
                    assert!(mhe.estimate().iter().all(|v| v.is_finite()), "run {run}: estimate {:?} after {log:#?}", mhe.estimate())
                }
            }
        }
    }
}
