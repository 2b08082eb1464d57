use ocp_macros::ocp;

ocp! {
    pub struct P;
    horizon = 10;
    state x[3];
    control v[3];
    dynamics discrete { for i in 0..3 { next(x[i]) = x[i] + v[i]; } }
    stage_residual { for i in 0..v[0] { x[i]; } }
}

fn main() {}
