use ocp_macros::ocp;

ocp! {
    pub struct P;
    horizon = 10;
    state x, theta;
    control v, w;
    dynamics discrete { next(x) = x + v * sec(theta); next(theta) = theta + floor(w); }
    stage_residual { x; theta; v; w; }
}

fn main() {}
