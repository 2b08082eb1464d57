//! The real-time path never allocates: a counting global allocator around
//! preparation, feedback and shift of every solver we ship, after warm-up.
//! And a solver's storage is a fixed set of buffers: the heap blocks it
//! holds once created do not grow with the horizon (each per-stage
//! quantity is one buffer for all stages), the precondition for carving a
//! solver out of one caller-provided buffer.
//!
//! clarabel 0.11 allocates once in every `solve()`: its timers rebuild a
//! hash map (`Timers::reset_timer` drops the sub-timers, and the first
//! insertion into the new map allocates 404 bytes). Nothing in its settings
//! turns that off. The clarabel tests therefore allow exactly that one
//! allocation per step and fail on anything our own code adds.

use generated_examples::models::bump::{bump_setup, Bump, BUMP_X0};
use generated_examples::models::gallery::{Cstr, Obstacle};
use generated_examples::models::grid_robot::stage_parameters;
use generated_examples::models::{AerialMpcS1, AerialMpcS2, GridRobot, PathFollowing, UnicycleQuartic};
use ocp_runtime::{ClarabelSettings, Globalization, Hessian, OcpModel, RiccatiSettings, RtiSolver, SolverSettings, Termination};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicIsize, AtomicUsize, Ordering};

struct Counting;

// Only allocations on the measuring thread count: the test harness and the
// other tests' threads allocate at any time.
thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
static BYTES: AtomicUsize = AtomicUsize::new(0);
/// Blocks allocated less blocks freed (a reallocation keeps its block).
static HELD: AtomicIsize = AtomicIsize::new(0);

fn counting() -> bool {
    COUNTING.try_with(|c| c.get()).unwrap_or(false)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counting() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
            BYTES.fetch_add(layout.size(), Ordering::Relaxed);
            HELD.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if counting() {
            HELD.fetch_sub(1, Ordering::Relaxed);
        }
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counting() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
            BYTES.fetch_add(new_size, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

// Tests in one binary run in parallel threads; the counter is global, so
// every measurement holds this lock.
static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Allocations made by `f`.
fn count(f: impl FnOnce()) -> (usize, usize) {
    ALLOCATIONS.store(0, Ordering::SeqCst);
    BYTES.store(0, Ordering::SeqCst);
    HELD.store(0, Ordering::SeqCst);
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    (ALLOCATIONS.load(Ordering::SeqCst), BYTES.load(Ordering::SeqCst))
}

/// Runs a few closed-loop steps, then counts the allocations of more.
fn loop_allocations<M: OcpModel>(settings: SolverSettings, x0: &[f64], p: &[f64]) -> (usize, usize) {
    loop_allocations_split::<M>(settings, x0, p, false)
}

/// As [`loop_allocations`]; `advanced`: each step an advanced-step
/// preparation at a prediction 1e-4 off the state, then the tangent feedback.
fn loop_allocations_split<M: OcpModel>(settings: SolverSettings, x0: &[f64], p: &[f64], advanced: bool) -> (usize, usize) {
    let _guard = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let mut s = RtiSolver::<M>::new(settings).unwrap();
    s.set_parameters_all(p).unwrap();
    s.initialize_by_simulation(x0, &vec![0.0; M::NU]).unwrap();
    let mut x = x0.to_vec();
    let mut xn = vec![0.0; M::NX];
    let step = |s: &mut RtiSolver<M>, x: &mut Vec<f64>, xn: &mut Vec<f64>| {
        if advanced {
            xn.iter_mut().zip(x.iter()).for_each(|(p, v)| *p = v + 1e-4);
            s.prepare_advanced(xn).unwrap();
        } else {
            s.prepare().unwrap();
        }
        let r = s.feedback(x).unwrap();
        assert!(r.step_taken, "{r:?}");
        M::dynamics(x, s.control(), p, xn).unwrap();
        x.copy_from_slice(xn);
        s.shift();
    };
    for _ in 0..3 {
        step(&mut s, &mut x, &mut xn);
    }
    count(|| {
        for _ in 0..5 {
            step(&mut s, &mut x, &mut xn);
        }
    })
}

/// clarabel's own per-solve allocation: at most one, 404 bytes, per step.
fn assert_only_clarabel_timers(what: &str, (n, bytes): (usize, usize), steps: usize) {
    assert!(n <= steps && bytes <= 404 * steps, "{what}: {n} allocations ({bytes} bytes) in {steps} steps");
    // ... and the counter does see allocations on this thread: clarabel's own.
    assert!(n >= 1, "{what}: no allocation seen at all, so the counter is not counting");
}

const S1_X0: [f64; 12] = [5.0, 1.0, 1.0, -1.0, -2.5, 2.5, 0.0, 0.0, 1.0, 1.57, 0.0, -1.57];
const S1_P: [f64; 5] = [0.1, 0.0, 0.0, 0.0, 0.0];

#[test]
fn clarabel_condensed_s1_adds_no_allocation() {
    let s = SolverSettings::default().qp(ClarabelSettings::condensed());
    assert_only_clarabel_timers("condensed S1", loop_allocations::<AerialMpcS1>(s, &S1_X0, &S1_P), 5);
}

#[test]
fn clarabel_sparse_s1_adds_no_allocation() {
    let s = SolverSettings::default().qp(ClarabelSettings::sparse());
    assert_only_clarabel_timers("sparse S1", loop_allocations::<AerialMpcS1>(s, &S1_X0, &S1_P), 5);
}

#[test]
fn clarabel_condensed_s2_adds_no_allocation() {
    let s = SolverSettings::default().qp(ClarabelSettings::condensed());
    assert_only_clarabel_timers("condensed S2", loop_allocations::<AerialMpcS2>(s, &S1_X0, &S1_P), 5);
}

#[test]
fn clarabel_unicycle_adds_no_allocation() {
    for qp in [ClarabelSettings::condensed(), ClarabelSettings::sparse()] {
        let label = format!("unicycle {:?}", qp.form);
        let s = SolverSettings::default().qp(qp);
        assert_only_clarabel_timers(&label, loop_allocations::<UnicycleQuartic>(s, &[0.0, 0.1, 0.0], &[]), 5);
    }
}

#[test]
fn riccati_ipm_allocates_nothing() {
    let riccati = || SolverSettings::default().qp(RiccatiSettings::default());
    let (n, bytes) = loop_allocations::<AerialMpcS1>(riccati(), &S1_X0, &S1_P);
    assert_eq!((n, bytes), (0, 0), "S1");
    let (n, bytes) = loop_allocations::<AerialMpcS2>(riccati(), &S1_X0, &S1_P);
    assert_eq!((n, bytes), (0, 0), "S2");
    let (n, bytes) = loop_allocations::<UnicycleQuartic>(riccati(), &[0.0, 0.1, 0.0], &[]);
    assert_eq!((n, bytes), (0, 0), "unicycle");
    let (n, bytes) = loop_allocations::<PathFollowing>(riccati(), &[-4.0, -0.7, 0.0, -4.0], &[]);
    assert_eq!((n, bytes), (0, 0), "path following");
    let p = stage_parameters(&[-4.5, -4.5, 3.0], 1.85, &[[-1.0, 4.0], [3.0, 3.0], [4.0, -4.0]]);
    let (n, bytes) = loop_allocations::<GridRobot>(riccati(), &[4.5, 4.5, -2.36], &p);
    assert_eq!((n, bytes), (0, 0), "grid robot");
}

#[test]
fn advanced_step_allocates_nothing() {
    let riccati = || SolverSettings::default().qp(RiccatiSettings::default());
    let (n, bytes) = loop_allocations_split::<AerialMpcS1>(riccati(), &S1_X0, &S1_P, true);
    assert_eq!((n, bytes), (0, 0), "S1");
    let (n, bytes) = loop_allocations_split::<AerialMpcS2>(riccati(), &S1_X0, &S1_P, true);
    assert_eq!((n, bytes), (0, 0), "S2");
    let (n, bytes) = loop_allocations_split::<UnicycleQuartic>(riccati(), &[0.0, 0.1, 0.0], &[], true);
    assert_eq!((n, bytes), (0, 0), "unicycle");
}

#[test]
fn solve_with_line_search_allocates_nothing() {
    let _guard = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let settings =
        SolverSettings::default().qp(RiccatiSettings::default()).globalization(Globalization::SimulatedCost).levenberg_marquardt(1e-9);
    let mut s = RtiSolver::<UnicycleQuartic>::new(settings).unwrap();
    s.set_weights_diagonal(&generated_examples::models::unicycle::s5_weights()).unwrap();
    s.initialize_by_simulation(&[0.0, 0.1, 0.0], &[0.01, 0.01]).unwrap();
    s.solve(&[0.0, 0.1, 0.0]).unwrap();
    let (n, bytes) = count(|| {
        s.shift();
        s.solve(&[0.01, 0.09, -0.05]).unwrap();
        s.objective().unwrap();
    });
    assert_eq!((n, bytes), (0, 0));
}

#[test]
fn gallery_rti_loops_allocate_nothing() {
    use generated_examples::models::gallery::{CartPole, Obstacle, CART_POLE_X0};
    let riccati = || SolverSettings::default().qp(RiccatiSettings::default());
    assert_eq!(loop_allocations::<Obstacle>(riccati(), &[0.0, 0.0, 0.0], &[]), (0, 0), "obstacle");
    assert_eq!(loop_allocations::<CartPole>(riccati(), &CART_POLE_X0, &[]), (0, 0), "cart-pole");
    assert_eq!(loop_allocations_split::<Obstacle>(riccati(), &[0.0, 0.0, 0.0], &[], true), (0, 0), "obstacle, advanced step");
    // A general cost (its Hessian and the convexity check) and nx 21.
    use generated_examples::models::chain::{chain_line, Chain5, CHAIN_START_END};
    use generated_examples::models::gallery::{Cstr, RaceCar, CSTR_X0, RACE_CAR_X0};
    assert_eq!(loop_allocations::<Cstr>(riccati(), &CSTR_X0, &[]), (0, 0), "reactor");
    assert_eq!(loop_allocations::<RaceCar>(riccati(), &RACE_CAR_X0, &[]), (0, 0), "race car");
    assert_eq!(loop_allocations::<Chain5>(riccati(), &chain_line(5, CHAIN_START_END), &[]), (0, 0), "chain");
    use generated_examples::models::gallery::{Crane, Quadrotor, CRANE_X0, QUADROTOR_X0};
    assert_eq!(loop_allocations::<Quadrotor>(riccati(), &QUADROTOR_X0, &[]), (0, 0), "quadrotor");
    assert_eq!(loop_allocations::<Crane>(riccati(), &CRANE_X0, &[]), (0, 0), "crane");
}

#[test]
fn exact_hessian_rti_loops_allocate_nothing() {
    // The second derivatives, the multipliers' recovery and the eigenvalue
    // regularization, on every back end (clarabel: its timers alone).
    use generated_examples::models::gallery::{CartPole, Obstacle, CART_POLE_X0};
    let exact = || SolverSettings::default().hessian(Hessian::Exact);
    assert_eq!(loop_allocations::<Obstacle>(exact(), &[0.0, 0.0, 0.0], &[]), (0, 0), "obstacle");
    assert_eq!(loop_allocations::<CartPole>(exact(), &CART_POLE_X0, &[]), (0, 0), "cart-pole");
    assert_eq!(loop_allocations::<AerialMpcS1>(exact(), &S1_X0, &S1_P), (0, 0), "S1");
    assert_eq!(loop_allocations_split::<Obstacle>(exact(), &[0.0, 0.0, 0.0], &[], true), (0, 0), "obstacle, advanced step");
    for qp in [ClarabelSettings::condensed(), ClarabelSettings::sparse()] {
        let label = format!("obstacle, exact, {:?}", qp.form);
        assert_only_clarabel_timers(&label, loop_allocations::<Obstacle>(exact().qp(qp), &[0.0, 0.0, 0.0], &[]), 5);
    }
}

#[test]
fn solve_leaving_a_saddle_allocates_nothing() {
    // The point mass past a bump, from its naive guess: the solve creeps on
    // the bump's line, searches along negative curvature and steps off it.
    let _guard = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let settings = SolverSettings::default().hessian(Hessian::Exact).max_iterations(100).termination(Termination::residuals(1e-8));
    let mut s = RtiSolver::<Bump>::new(settings).unwrap();
    bump_setup(&mut s).unwrap();
    s.solve(&BUMP_X0).unwrap();
    bump_setup(&mut s).unwrap();
    s.reset_warm_start();
    let mut report = None;
    let (n, bytes) = count(|| {
        report = Some(s.solve(&BUMP_X0).unwrap());
    });
    let report = report.unwrap();
    assert!(report.converged && report.saddle_escapes >= 1, "{report:?}");
    assert_eq!((n, bytes), (0, 0));
}

#[test]
fn solve_with_either_line_search_allocates_nothing() {
    // S1: soft and hard path rows, terminal rows, bounds; the exact Hessian
    // (solve's default) and Gauss-Newton.
    let _guard = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    for globalization in [Globalization::FilterLineSearch, Globalization::MeritLineSearch] {
        for hessian in [Hessian::Exact, Hessian::GaussNewton] {
            let settings = SolverSettings::default().globalization(globalization).solve_hessian(hessian).max_iterations(5);
            let mut s = RtiSolver::<AerialMpcS1>::new(settings).unwrap();
            s.set_parameters_all(&S1_P).unwrap();
            s.initialize_by_simulation(&S1_X0, &[0.0; 9]).unwrap();
            s.solve(&S1_X0).unwrap();
            let (n, bytes) = count(|| {
                s.shift();
                s.solve(&S1_X0).unwrap();
                s.objective().unwrap();
            });
            assert_eq!((n, bytes), (0, 0), "{globalization:?}, {hessian:?}");
        }
    }
}

#[test]
fn mhe_and_ekf_updates_and_restarts_allocate_nothing() {
    use generated_examples::models::relative::{input_weights, measurement_weights, INPUT_STD};
    use generated_examples::models::RelativeMhe30;
    use generated_examples::scenarios::chapter6::{measure, plant_step};
    use ocp_runtime::{Ekf, Mhe, MheSettings};
    let _guard = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let mut mhe = Mhe::<RelativeMhe30>::new(MheSettings::default(), &measurement_weights(0.0167, 0.0175), &input_weights()).unwrap();
    let mut ekf = Ekf::<RelativeMhe30>::new(&INPUT_STD, &[0.0167, 0.0175, 0.0175]).unwrap();
    let mut x = [4.0, 1.0, 0.5, 0.3];
    let o = [0.1, 0.0, 0.0, 0.0];
    let u = [0.3, 0.0, 0.1];
    let odo = [0.3, 0.0, 0.1, 0.1, 0.0, 0.0];
    let mut a0 = [0.0; 16];
    for i in 0..4 {
        a0[i * 5] = 1.0;
    }
    mhe.initialize(&[3.9, 1.1, 0.5, 0.0], &a0).unwrap();
    ekf.initialize(&[3.9, 1.1, 0.5, 0.0], &a0).unwrap();
    mhe.update(Some(&measure(&x)), None).unwrap();
    // Fill the window (so the arrival-cost update runs too), then count.
    for _ in 0..35 {
        plant_step(&mut x, &u, &o, 0.1);
        mhe.update(Some(&measure(&x)), Some(&odo)).unwrap();
    }
    let mut y = measure(&x);
    let (n, bytes) = count(|| {
        for k in 0..5 {
            plant_step(&mut x, &u, &o, 0.1);
            y = measure(&x);
            // A lost packet among them.
            let yk = if k == 2 { None } else { Some(&y[..]) };
            mhe.update(yk, Some(&odo)).unwrap();
            // The split update too, a lost measurement among them.
            plant_step(&mut x, &u, &o, 0.1);
            y = measure(&x);
            mhe.prepare_update(Some(&odo)).unwrap();
            mhe.finish_update(if k == 3 { None } else { Some(&y[..]) }).unwrap();
            ekf.predict(&odo).unwrap();
            ekf.correct(&y).unwrap();
        }
        // A restart, as the Chapter 6 loop makes after a blackout.
        mhe.initialize(&[x[0], x[1], x[2], 0.0], &a0).unwrap();
        ekf.initialize(&[x[0], x[1], x[2], 0.0], &a0).unwrap();
        mhe.update(Some(&y), None).unwrap();
    });
    assert_eq!((n, bytes), (0, 0), "MHE and EKF updates or restarts allocated");
}

#[test]
fn huber_mhe_updates_allocate_nothing() {
    use generated_examples::models::relative::{input_weights, measurement_weights};
    use generated_examples::models::RelativeMhe30Robust;
    use generated_examples::scenarios::chapter6::{measure, plant_step};
    use ocp_runtime::{Mhe, MheSettings};
    let _guard = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let settings = MheSettings { iterations: 2, ..MheSettings::default() };
    let mut mhe = Mhe::<RelativeMhe30Robust>::new(settings, &measurement_weights(0.0167, 0.0175), &input_weights()).unwrap();
    let (mut x, o, u, odo) = ([4.0, 1.0, 0.5, 0.3], [0.1, 0.0, 0.0, 0.0], [0.3, 0.0, 0.1], [0.3, 0.0, 0.1, 0.1, 0.0, 0.0]);
    let mut a0 = [0.0; 16];
    for i in 0..4 {
        a0[i * 5] = 1.0;
    }
    mhe.initialize(&[3.9, 1.1, 0.5, 0.0], &a0).unwrap();
    for _ in 0..35 {
        plant_step(&mut x, &u, &o, 0.1);
        mhe.update(Some(&measure(&x)), Some(&odo)).unwrap();
    }
    let mut y = measure(&x);
    let (n, bytes) = count(|| {
        for k in 0..5 {
            plant_step(&mut x, &u, &o, 0.1);
            y = measure(&x);
            // An outlier among them, so that a row is reweighted.
            if k == 2 {
                y[0] += 3.0;
            }
            mhe.update(Some(&y), Some(&odo)).unwrap();
            plant_step(&mut x, &u, &o, 0.1);
            mhe.prepare_update(Some(&odo)).unwrap();
            mhe.finish_update(Some(&measure(&x))).unwrap();
        }
    });
    assert!(mhe.downweighted_measurements() > 0);
    assert_eq!((n, bytes), (0, 0), "Huber MHE updates allocated");
}

#[test]
fn replacing_a_guess_that_overflows_allocates_nothing() {
    let _guard = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let mut s = RtiSolver::<UnicycleQuartic>::new(SolverSettings::default().qp(RiccatiSettings::default())).unwrap();
    let x0 = [0.0, 0.1, 0.0];
    assert!(s.solve(&x0).unwrap().converged);
    let (n, bytes) = count(|| {
        // States whose cost overflows: the second failed feedback
        // replaces the guess.
        for k in 1..=s.horizon() {
            s.set_state_guess(k, &[1e200, 1e200, 0.0]).unwrap();
        }
        for _ in 0..2 {
            assert!(!s.feedback(&x0).unwrap().step_taken);
        }
        assert!(s.feedback(&x0).unwrap().step_taken);
        for k in 1..=s.horizon() {
            s.set_state_guess(k, &[1e200, 1e200, 0.0]).unwrap();
        }
        assert!(s.solve(&x0).unwrap().converged);
    });
    assert_eq!((n, bytes), (0, 0));
}

/// The heap blocks a solver of `M` over `n` stages holds once created.
fn blocks_held<M: OcpModel>(settings: SolverSettings, n: usize) -> isize {
    let _guard = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let mut solver = None;
    count(|| solver = Some(RtiSolver::<M>::new(settings.horizon(n)).expect("the solver is created")));
    HELD.load(Ordering::SeqCst)
}

fn same_blocks_at_every_horizon<M: OcpModel>(what: &str, settings: SolverSettings) {
    let counts: Vec<isize> = [4, 20, 60].iter().map(|&n| blocks_held::<M>(settings.clone(), n)).collect();
    assert!(counts[0] > 0, "{what}: the counter saw nothing");
    assert!(counts.iter().all(|&c| c == counts[0]), "{what}: blocks held at N = 4, 20, 60: {counts:?}");
}

#[test]
fn the_blocks_a_solver_holds_do_not_grow_with_its_horizon() {
    same_blocks_at_every_horizon::<Cstr>("Cstr, Gauss-Newton", SolverSettings::default());
    same_blocks_at_every_horizon::<Obstacle>("Obstacle, Gauss-Newton", SolverSettings::default());
    same_blocks_at_every_horizon::<AerialMpcS1>("S1", SolverSettings::default());
    let exact = SolverSettings { hessian: Hessian::Exact, ..SolverSettings::default() };
    same_blocks_at_every_horizon::<Obstacle>("Obstacle, exact Hessian", exact);
    for (what, form) in [("sparse", ClarabelSettings::sparse()), ("condensed", ClarabelSettings::condensed())] {
        same_blocks_at_every_horizon::<Obstacle>(&format!("Obstacle, clarabel {what}"), SolverSettings::default().qp(form));
    }
}
