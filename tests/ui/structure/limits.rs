use ocp_macros::ocp;

ocp! {
    pub struct P;
    horizon = 10;
    const zero = 0.0;
    state x, big[1000000000000];
    control u;
    dynamics discrete { next(x) = x + 0.1 * u / zero; }
    stage_residual { for i in 0..1000 { for j in 0..1000 { x * i + j; } } }
}

fn main() {}
