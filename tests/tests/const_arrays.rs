//! Constant arrays in the language: `const k = [..];`, indexed by loop
//! variables or other compile-time integers, give the same model as the
//! constants written out.

use ocp_macros::ocp;
use ocp_runtime::OcpModel;

ocp! {
    /// Three masses on springs, their constants in arrays.
    pub struct Springs;
    horizon = 10;
    const k = [1.0, 2.0, 4.0], m = [1.0, 0.5, 0.25];
    state p[3], v[3];
    control f[3];
    dynamics ode(rk4, dt = 0.1) {
        for i in 0..3 {
            der(p[i]) = v[i];
            der(v[i]) = (f[i] - k[i] * p[i]) / m[2 * i - i];
        }
    }
    stage_residual { for i in 0..3 { p[i]; f[i] * k[i]; } }
    terminal_residual { for i in 0..3 { p[i]; } }
}

ocp! {
    /// The same, written out.
    pub struct SpringsWrittenOut;
    horizon = 10;
    state p[3], v[3];
    control f[3];
    dynamics ode(rk4, dt = 0.1) {
        der(p[0]) = v[0];
        der(v[0]) = (f[0] - 1.0 * p[0]) / 1.0;
        der(p[1]) = v[1];
        der(v[1]) = (f[1] - 2.0 * p[1]) / 0.5;
        der(p[2]) = v[2];
        der(v[2]) = (f[2] - 4.0 * p[2]) / 0.25;
    }
    stage_residual { p[0]; f[0] * 1.0; p[1]; f[1] * 2.0; p[2]; f[2] * 4.0; }
    terminal_residual { p[0]; p[1]; p[2]; }
}

#[test]
fn constant_arrays_give_the_model_written_out() {
    let x = [0.3, -0.2, 0.1, 0.5, -0.4, 0.2];
    let u = [1.0, -0.5, 0.25];
    let (mut a, mut b) = ([0.0; 6], [0.0; 6]);
    Springs::dynamics(&x, &u, &[], &mut a).unwrap();
    SpringsWrittenOut::dynamics(&x, &u, &[], &mut b).unwrap();
    assert_eq!(a, b);
    let (mut ra, mut rb) = ([0.0; 6], [0.0; 6]);
    Springs::stage_residual(&x, &u, &[], &mut ra).unwrap();
    SpringsWrittenOut::stage_residual(&x, &u, &[], &mut rb).unwrap();
    assert_eq!(ra, rb);
}
