//! Problems the thesis does not have, each checked against IPOPT
//! (`references/*.py` write the references; a test of the same name under
//! `tests/tests/` compares, and `--example NAME` runs it).

use ocp_runtime::{ocp, RtiSolver, SolverError};

ocp! {
    /// A unicycle past a hard disc at (1.5, 0.05) of radius 0.5.
    pub struct Obstacle;
    horizon = 30;
    const ox = 1.5, oy = 0.05, r = 0.5;
    state x, y, theta;
    control v, w;
    dynamics ode(rk4, dt = 0.1, steps = 1) {
        der(x) = v * cos(theta);
        der(y) = v * sin(theta);
        der(theta) = w;
    }
    stage_residual { x; y; theta; v; w; }
    terminal_residual { x; y; theta; }
    bounds {
        -1.0 <= v <= 1.0;
        -2.0 <= w <= 2.0;
    }
    path_constraints(with_terminal) {
        sq(x - ox) + sq(y - oy) >= sq(r);
    }
}

/// Weights and references of [`Obstacle`]: the stage residual
/// `(x, y, theta, v, w)` weighted `diag(1, 1, 0.1, 0.1, 0.1)` against
/// `(3, 0, 0, 0, 0)`, the terminal `diag(10, 10, 1)` against `(3, 0, 0)`.
pub fn obstacle_setup(s: &mut RtiSolver<Obstacle>) -> Result<(), SolverError> {
    s.set_weights_diagonal(&[1.0, 1.0, 0.1, 0.1, 0.1])?;
    s.set_terminal_weight_diagonal(&[10.0, 10.0, 1.0])?;
    for k in 0..s.horizon() {
        s.set_reference(k, &[3.0, 0.0, 0.0, 0.0, 0.0])?;
    }
    s.set_terminal_reference(&[3.0, 0.0, 0.0])
}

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

/// The cart-pole's start: hanging, at rest.
pub const CART_POLE_X0: [f64; 4] = [0.0, std::f64::consts::PI, 0.0, 0.0];

/// Weights of [`CartPole`] (references zero: upright at the origin):
/// `diag(10, 10, 0.1, 0.1, 0.01)` on `(p, theta, v, omega, force)`, the
/// terminal `diag(100, 100, 10, 10)`; the guess hanging.
pub fn cart_pole_setup(s: &mut RtiSolver<CartPole>) -> Result<(), SolverError> {
    s.set_weights_diagonal(&[10.0, 10.0, 0.1, 0.1, 0.01])?;
    s.set_terminal_weight_diagonal(&[100.0, 100.0, 10.0, 10.0])?;
    for k in 0..=s.horizon() {
        s.set_state_guess(k, &CART_POLE_X0)?;
    }
    Ok(())
}

ocp! {
    /// An isothermal van de Vusse reactor (A -> B -> C, 2A -> D) whose
    /// feed rate `f` (1/h) is chosen to make B: the economic stage cost
    /// `-dt f c_B` (B leaving with the outflow), a small price `1e-4 f^2`
    /// on the feed as a least-squares row, and B left in the tank valued
    /// at the end. Concentrations in mol/L, time in hours.
    pub struct Cstr;
    horizon = 40;
    const k1 = 50.0, k2 = 100.0, k3 = 10.0, caf = 10.0, h = 0.005, price_n = 0.05;
    state ca, cb;
    control f;
    dynamics ode(rk4, dt = 0.005, steps = 2) {
        der(ca) = f * (caf - ca) - k1 * ca - k3 * sq(ca);
        der(cb) = -f * cb + k1 * ca - k2 * cb;
    }
    stage_residual { f; }
    stage_cost { -h * f * cb; }
    terminal_cost { -price_n * cb; }
    bounds {
        5.0 <= f <= 150.0;
        0.0 <= ca <= 10.0;
        0.0 <= cb <= 10.0;
    }
}

/// The reactor's start.
pub const CSTR_X0: [f64; 2] = [1.0, 0.5];

/// The feed's price `1e-4` as the weight of [`Cstr`]'s residual row; the
/// naive guess: every state at the start, the feed at its lower bound.
pub fn cstr_setup(s: &mut RtiSolver<Cstr>) -> Result<(), SolverError> {
    s.set_weights_diagonal(&[1e-4])?;
    for k in 0..=s.horizon() {
        s.set_state_guess(k, &CSTR_X0)?;
    }
    for k in 0..s.horizon() {
        s.set_control_guess(k, &[5.0])?;
    }
    Ok(())
}

ocp! {
    /// A kinematic bicycle on a winding track, in the track's curvilinear
    /// coordinates: progress `s`, lateral offset `n`, heading `alpha`
    /// relative to the track, speed `v`; the controls are the acceleration
    /// `a` and the steering angle `delta`. The track's curvature is
    /// `kappa(s) = 0.5 sin(0.5 s)` (1/m); the car stays within 0.3 m of its
    /// centre line.
    pub struct RaceCar;
    horizon = 40;
    const wheelbase = 0.3, half_width = 0.3;
    state s, n, alpha, v;
    control a, delta;
    dynamics ode(rk4, dt = 0.05, steps = 2) {
        let kappa = 0.5 * sin(0.5 * s);
        let sdot = v * cos(alpha) / (1.0 - n * kappa);
        der(s) = sdot;
        der(n) = v * sin(alpha);
        der(alpha) = v * tan(delta) / wheelbase - kappa * sdot;
        der(v) = a;
    }
    stage_residual { s; n; alpha; v; a; delta; }
    terminal_residual { s; n; alpha; v; }
    bounds {
        -4.0 <= a <= 2.0;
        -0.5 <= delta <= 0.5;
    }
    path_constraints(with_terminal) {
        -half_width <= n <= half_width;
    }
}

/// The race car's start: 0.1 m off the centre line, heading along it, at 1 m/s.
pub const RACE_CAR_X0: [f64; 4] = [0.0, 0.1, 0.0, 1.0];

/// The race car's set-up: the progress reference `s_k = 3 t_k` (3 m/s, faster
/// than it starts) weighted 1, the offset 1, the heading 0.1, the speed
/// against 3 m/s 0.1, the controls 0.01 and 1 (the terminal weights ten
/// times the stage's); the guess every state at the start, zero controls.
pub fn race_car_setup(s: &mut RtiSolver<RaceCar>) -> Result<(), SolverError> {
    s.set_weights_diagonal(&[1.0, 1.0, 0.1, 0.1, 0.01, 1.0])?;
    s.set_terminal_weight_diagonal(&[10.0, 10.0, 1.0, 1.0])?;
    let horizon = s.horizon();
    for k in 0..horizon {
        s.set_reference(k, &[3.0 * 0.05 * k as f64, 0.0, 0.0, 3.0, 0.0, 0.0])?;
    }
    s.set_terminal_reference(&[3.0 * 0.05 * horizon as f64, 0.0, 0.0, 3.0])?;
    for k in 0..=horizon {
        s.set_state_guess(k, &RACE_CAR_X0)?;
    }
    Ok(())
}

ocp! {
    /// A quadrotor as a rigid body: position `p`, velocity `v` (world
    /// frame, z up), attitude quaternion `q = (qw, qx, qy, qz)` (body to
    /// world), body rates `w`; the controls are the four rotor thrusts (N)
    /// in the plus configuration, rotors 1 and 3 on the body's x axis.
    /// Rotor i's drag torque is `c T_i` about z, alternating in sign.
    pub struct Quadrotor;
    horizon = 40;
    const mass = 0.5, g = 9.81, arm = 0.17, c = 0.01;
    const inertia = [3.2e-3, 3.2e-3, 5.5e-3];
    state px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz;
    control t[4];
    dynamics ode(rk4, dt = 0.05, steps = 1) {
        let thrust = t[0] + t[1] + t[2] + t[3];
        der(px) = vx;
        der(py) = vy;
        der(pz) = vz;
        // The thrust along the body's z axis, rotated into the world frame.
        der(vx) = 2.0 * (qw * qy + qx * qz) * thrust / mass;
        der(vy) = 2.0 * (qy * qz - qw * qx) * thrust / mass;
        der(vz) = (qw * qw - qx * qx - qy * qy + qz * qz) * thrust / mass - g;
        der(qw) = -0.5 * (qx * wx + qy * wy + qz * wz);
        der(qx) = 0.5 * (qw * wx + qy * wz - qz * wy);
        der(qy) = 0.5 * (qw * wy + qz * wx - qx * wz);
        der(qz) = 0.5 * (qw * wz + qx * wy - qy * wx);
        // Euler's equations: J w' = tau - w x J w.
        der(wx) = (arm * (t[1] - t[3]) - (inertia[2] - inertia[1]) * wy * wz) / inertia[0];
        der(wy) = (arm * (t[2] - t[0]) - (inertia[0] - inertia[2]) * wz * wx) / inertia[1];
        der(wz) = (c * (t[0] - t[1] + t[2] - t[3]) - (inertia[1] - inertia[0]) * wx * wy) / inertia[2];
    }
    stage_residual {
        px; py; pz; vx; vy; vz; qx; qy; qz; wx; wy; wz;
        for i in 0..4 { t[i]; }
    }
    terminal_residual { px; py; pz; vx; vy; vz; qx; qy; qz; wx; wy; wz; }
    bounds { for i in 0..4 { 0.0 <= t[i] <= 3.0; } }
}

/// The quadrotor's start: hovering level at the origin.
pub const QUADROTOR_X0: [f64; 13] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];

/// Each rotor's thrust in hover, `m g / 4`.
pub const QUADROTOR_HOVER: f64 = 0.5 * 9.81 / 4.0;

/// The quadrotor's set-up: fly to `(1, 1, 0.5)` and hover there level. The
/// position weighted 10, the velocity 1, the attitude's vector part 1, the
/// rates 0.1, the thrusts against hover 0.1 (the terminal ten times the
/// stage's); the guess every state at the start, zero thrust.
pub fn quadrotor_setup(s: &mut RtiSolver<Quadrotor>) -> Result<(), SolverError> {
    let mut w = [0.0; 16];
    w[..3].fill(10.0);
    w[3..9].fill(1.0);
    w[9..12].fill(0.1);
    w[12..].fill(0.1);
    s.set_weights_diagonal(&w)?;
    let mut wn = [0.0; 12];
    wn.iter_mut().zip(&w).for_each(|(n, w)| *n = 10.0 * w);
    s.set_terminal_weight_diagonal(&wn)?;
    let mut r = [0.0; 16];
    r[..3].copy_from_slice(&[1.0, 1.0, 0.5]);
    r[12..].fill(QUADROTOR_HOVER);
    for k in 0..s.horizon() {
        s.set_reference(k, &r)?;
    }
    s.set_terminal_reference(&r[..12])?;
    for k in 0..=s.horizon() {
        s.set_state_guess(k, &QUADROTOR_X0)?;
    }
    Ok(())
}

ocp! {
    /// An overhead crane with a hoist (ACADO's crane example, kinematic
    /// form): the cart's position `x`, the rope's length `l`, the load's
    /// swing angle `theta` and their rates; the controls are the cart's and
    /// the hoist's accelerations. The load hangs at `(x + l sin theta,
    /// -l cos theta)`; the residual tracks the load, not the cart, and the
    /// swing is bounded.
    pub struct Crane;
    horizon = 40;
    const g = 9.81;
    state x, l, theta, vx, vl, omega;
    control ax, al;
    dynamics ode(rk4, dt = 0.1, steps = 2) {
        der(x) = vx;
        der(l) = vl;
        der(theta) = omega;
        der(vx) = ax;
        der(vl) = al;
        der(omega) = -(ax * cos(theta) + g * sin(theta) + 2.0 * vl * omega) / l;
    }
    stage_residual { x + l * sin(theta); l; vx; vl; omega; ax; al; }
    terminal_residual { x + l * sin(theta); l; vx; vl; omega; }
    bounds {
        -2.0 <= ax <= 2.0;
        -1.0 <= al <= 1.0;
        -0.1 <= theta <= 0.1;
        0.2 <= l <= 1.5;
    }
}

/// The crane's start: the cart at rest at the origin, the load 0.5 m below it.
pub const CRANE_X0: [f64; 6] = [0.0, 0.5, 0.0, 0.0, 0.0, 0.0];

/// The crane's set-up: carry the load 2 m and lower it to 1 m below the
/// rail. The load's position weighted 10, the rope's length 10, the rates
/// 0.1, the accelerations 0.1 (the terminal ten times the stage's); the
/// guess every state at the start, zero accelerations.
pub fn crane_setup(s: &mut RtiSolver<Crane>) -> Result<(), SolverError> {
    s.set_weights_diagonal(&[10.0, 10.0, 0.1, 0.1, 0.1, 0.1, 0.1])?;
    s.set_terminal_weight_diagonal(&[100.0, 100.0, 1.0, 1.0, 1.0])?;
    for k in 0..s.horizon() {
        s.set_reference(k, &[2.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0])?;
    }
    s.set_terminal_reference(&[2.0, 1.0, 0.0, 0.0, 0.0])?;
    for k in 0..=s.horizon() {
        s.set_state_guess(k, &CRANE_X0)?;
    }
    Ok(())
}
