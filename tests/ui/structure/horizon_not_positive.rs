use ocp_macros::ocp;

ocp! {
    pub struct P;
    horizon = 0;
    state x;
    control v;
    dynamics discrete { next(x) = x + v; }
    stage_residual { x; v; }
}

ocp! {
    pub struct Q;
    horizon = 2.5;
    state x;
    control v;
    dynamics discrete { next(x) = x + v; }
    stage_residual { x; v; }
}

fn main() {}
