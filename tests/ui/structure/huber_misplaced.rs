use ocp_macros::{mhe, ocp};

// `huber(k)` belongs on `mhe!` measurement rows, with a positive threshold.
ocp! {
    pub struct P;
    horizon = 10;
    state x;
    control v;
    dynamics discrete { next(x) = x + v; }
    stage_residual { huber(0.1) x; v; }
    bounds { huber(1.0) -1.0 <= v <= 1.0; }
}

mhe! {
    pub struct E;
    window = 10;
    state x;
    input v;
    dynamics discrete { next(x) = x + v; }
    measurement { huber(-0.5) x; }
}

mhe! {
    pub struct F;
    window = 10;
    state x;
    input v;
    dynamics discrete { next(x) = x + v; }
    measurement { huber(1.0, 2.0) x; }
}

fn main() {}
