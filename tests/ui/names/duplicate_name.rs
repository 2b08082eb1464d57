use ocp_macros::ocp;

ocp! {
    pub struct P;
    horizon = 10;
    const x = 2.0;
    state x, theta;
    control v, theta;
    dynamics discrete { next(theta) = theta + v; }
    stage_residual { theta; v; }
}

fn main() {}
