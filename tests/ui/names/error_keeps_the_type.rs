use ocp_macros::ocp;

// A declaration with an error still declares its type, so that the code
// naming it reports no second error.
ocp! {
    pub struct P;
    horizon = 10;
    state x;
    control v;
    dynamics discrete { next(x) = x + vv; }
    stage_residual { x; v; }
}

fn main() {
    let _model = P;
}
