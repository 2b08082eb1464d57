use ocp_macros::ocp;

ocp! {
    pub struct P;
    horizon = 10;
    const k = [1.0, 2.0], empty = [];
    state x;
    control u;
    dynamics discrete { next(x) = k[2] * x + k * u; }
    stage_residual { x; u; }
}

fn main() {}
