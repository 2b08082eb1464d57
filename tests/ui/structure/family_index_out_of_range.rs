use ocp_macros::ocp;

ocp! {
    pub struct P;
    horizon = 10;
    state x[3];
    control v[3];
    dynamics discrete { for i in 0..3 { next(x[i]) = x[i] + v[i + 1]; } }
    stage_residual { x; v[0]; }
}

fn main() {}
