use ocp_macros::ocp;

ocp! {
    pub struct P;
    horizon = 10;
    state x, theta;
    control v, w;
    dynamics discrete { next(x) = x + v; next(theta) = theta + w; }
    stage_residual { x; theta; v; w; speed; }
    bounds { -1.0 <= omega <= 1.0; 0.0 <= x <= 1.0; 0.0 <= x <= 2.0; }
}

fn main() {}
