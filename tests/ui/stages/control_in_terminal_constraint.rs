use ocp_macros::ocp;

ocp! {
    pub struct P;
    horizon = 10;
    state x, theta;
    control v, w;
    dynamics discrete { next(x) = x + v; next(theta) = theta + w; }
    stage_residual { x; theta; v; w; }
    path_constraints(with_terminal) { x + v <= 1.0; }
}

fn main() {}
