#![no_std]
//! A closed loop that needs nothing from `std`: a unicycle parked past a
//! soft obstacle by the RTI MPC, its state estimated from a beacon's range
//! and bearing by the MHE, with an EKF beside it. The `no_std` binary runs
//! it on the runtime without `std`; the host tests run it on the runtime
//! with `std` and compare the two.

use ocp_runtime::{mhe, ocp, Clock, Ekf, Mhe, MheSettings, OcpModel, RtiSolver, SolverError, SolverSettings, Timings};

ocp! {
    /// A unicycle driven to (2, 0) past a disc of radius 0.4 at (1, 0.05),
    /// a soft constraint.
    pub struct Parking;
    horizon = 20;
    const ox = 1.0, oy = 0.05, r = 0.4;
    state x, y, theta;
    control v, w;
    dynamics ode(rk4, dt = 0.1) {
        der(x) = v * cos(theta);
        der(y) = v * sin(theta);
        der(theta) = w;
    }
    stage_residual { x; y; theta; v; w; }
    terminal_residual { x; y; theta; }
    bounds {
        -0.5 <= v <= 0.5;
        -1.0 <= w <= 1.0;
    }
    path_constraints {
        soft(l1 = 100.0, l2 = 100.0) sqrt(sq(x - ox) + sq(y - oy)) >= r;
    }
}

mhe! {
    /// The same unicycle seen from a beacon at (-2, -2): range and bearing,
    /// the speeds as measured inputs.
    pub struct Beacon;
    window = 10;
    const bx = -2.0, by = -2.0;
    state x, y, theta;
    input v, w;
    dynamics ode(rk4, dt = 0.1) {
        der(x) = v * cos(theta);
        der(y) = v * sin(theta);
        der(theta) = w;
    }
    measurement {
        sqrt(sq(x - bx) + sq(y - by));
        atan2(y - by, x - bx);
    }
}

/// Closed-loop steps [`run`] takes.
pub const STEPS: usize = 40;

/// One step of the closed loop.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Record {
    /// The plant's true state before the step.
    pub state: [f64; 3],
    /// The MHE's estimate the MPC was given.
    pub estimate: [f64; 3],
    /// The EKF's estimate, beside it.
    pub ekf: [f64; 3],
    /// The control applied.
    pub control: [f64; 2],
    /// The QP's interior-point iterations.
    pub qp_iterations: u32,
}

/// The solvers of the loop, made once; [`Loop::step`] allocates nothing.
pub struct Loop {
    mpc: RtiSolver<Parking>,
    mhe: Mhe<Beacon>,
    ekf: Ekf<Beacon>,
    plant: [f64; 3],
    last_control: Option<[f64; 2]>,
}

impl Loop {
    /// The MPC with its weights and target, the estimators started off the
    /// truth.
    pub fn new() -> Result<Self, SolverError> {
        let mut mpc = RtiSolver::<Parking>::new(SolverSettings::default())?;
        mpc.set_weights_diagonal(&[1.0, 1.0, 0.1, 0.1, 0.1])?;
        mpc.set_terminal_weight_diagonal(&[10.0, 10.0, 1.0])?;
        for k in 0..mpc.horizon() {
            mpc.set_reference(k, &[2.0, 0.0, 0.0, 0.0, 0.0])?;
        }
        mpc.set_terminal_reference(&[2.0, 0.0, 0.0])?;
        let (range_std, bearing_std, speed_std) = (0.02f64, 0.01f64, 0.05f64);
        let meas_weight = [1.0 / (range_std * range_std), 1.0 / (bearing_std * bearing_std)];
        let input_weight = [1.0 / (speed_std * speed_std); 2];
        let mut mhe = Mhe::<Beacon>::new(MheSettings::default(), &meas_weight, &input_weight)?;
        let guess = [0.1, -0.1, 0.05];
        mhe.initialize(&guess, &[100.0, 0.0, 0.0, 0.0, 100.0, 0.0, 0.0, 0.0, 100.0])?;
        let mut ekf = Ekf::<Beacon>::new(&[speed_std; 2], &[range_std, bearing_std])?;
        ekf.initialize(&guess, &[0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.01])?;
        Ok(Loop { mpc, mhe, ekf, plant: [0.0; 3], last_control: None })
    }

    /// The clock the MPC times its phases with ([`RtiSolver::set_clock`]).
    pub fn set_clock(&mut self, clock: Option<Clock>) {
        self.mpc.set_clock(clock);
    }

    /// The MPC's phase times of the last step.
    pub fn timings(&self) -> Timings {
        self.mpc.timings()
    }

    /// One sample: measure, estimate, control, move the plant.
    pub fn step(&mut self, k: usize) -> Result<Record, SolverError> {
        let mut y = [0.0; 2];
        Beacon::terminal_residual(&self.plant, &[], &mut y)?;
        // A deterministic disturbance in place of noise: the same in every build.
        let kf = k as f64;
        y[0] += 0.01 * if k % 3 == 0 { 1.0 } else { -0.5 };
        y[1] += 0.005 * if k % 2 == 0 { 1.0 } else { -1.0 } * (1.0 + kf / STEPS as f64);
        let u_read = self.last_control.map(|u| [u[0] + 0.01, u[1] - 0.01]);
        self.mhe.update(Some(&y), u_read.as_ref().map(|u| &u[..]))?;
        if let Some(u) = &u_read {
            self.ekf.predict(u)?;
        }
        self.ekf.correct(&y)?;
        let mut estimate = [0.0; 3];
        estimate.copy_from_slice(self.mhe.estimate());
        let mut ekf = [0.0; 3];
        ekf.copy_from_slice(self.ekf.estimate());

        self.mpc.prepare()?;
        let report = self.mpc.feedback(&estimate)?;
        let mut control = [0.0; 2];
        control.copy_from_slice(self.mpc.control());
        let record = Record { state: self.plant, estimate, ekf, control, qp_iterations: report.qp_iterations };
        let mut next = [0.0; 3];
        Beacon::dynamics(&self.plant, &control, &[], &mut next)?;
        self.plant = next;
        self.last_control = Some(control);
        self.mpc.shift();
        Ok(record)
    }
}

/// The whole closed loop from the origin, each step's record handed to
/// `sink`.
pub fn run(mut sink: impl FnMut(usize, &Record)) -> Result<(), SolverError> {
    let mut l = Loop::new()?;
    for k in 0..STEPS {
        let r = l.step(k)?;
        sink(k, &r);
    }
    Ok(())
}

/// A record as one line of text, every number in the shortest form that
/// reads back to the same `f64`: `step k state .. estimate .. ekf ..
/// control .. iterations n`.
pub struct Line<'a>(pub usize, pub &'a Record);

impl core::fmt::Display for Line<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let r = self.1;
        write!(f, "step {}", self.0)?;
        for (name, values) in [("state", &r.state[..]), ("estimate", &r.estimate[..]), ("ekf", &r.ekf[..]), ("control", &r.control[..])] {
            write!(f, " {name}")?;
            for v in values {
                write!(f, " {v:?}")?;
            }
        }
        write!(f, " iterations {}", r.qp_iterations)
    }
}
