use ocp_macros::ocp;

ocp! {
    pub struct P;
    horizon = 10;
    state x, theta;
    control v, w;
    dynamics discrete { next(x) = x + v; next(theta) = theta + w; }
    stage_residual { x^2; theta; v; w; }
}

fn main() {}
