use ocp_macros::ocp;

ocp! {
    pub struct P;
    horizon = 10;
    state x, y, theta;
    control v;
    dynamics ode(rk4, dt = 0.1, steps = 2) { der(x) = v * cos(theta); next(y) = y; }
    stage_residual { x; y; v; }
}

fn main() {}
