//! Every function of the language through emitted code: values against
//! the same formulas in Rust, first and second derivatives against central
//! differences.
//! It needs no generated-examples model, so that a mutant of the emitter
//! is tested in seconds.

mod support;

use ocp_runtime::OcpModel;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use support::{check_hessians, check_point};

ocp_runtime::ocp! {
    /// Every function of the language in emitted code: one residual row
    /// each (arguments kept inside their domains at the test's points:
    /// |x|, |u| < 0.5, w > 0.5), a path row with `if` and a terminal row.
    pub struct AllFunctions;
    horizon = 3;
    state x, y, w;
    control u;
    dynamics discrete {
        next(x) = x + 0.1 * tanh(u);
        next(y) = y + 0.1 * sinh(x) * cosh(u);
        next(w) = w * exp(0.01 * u);
    }
    stage_residual {
        sin(x) * cos(y); tan(x + u); asin(x); acos(y * u); atan(x * y);
        atan2(y, w); sinh(u); cosh(x); tanh(x * u); exp(x - u); ln(w);
        sqrt(w + x * x); abs(x - 0.7); sabs(u, 1e-3); sq(x + u);
        pow(w, y); powi(x + u, 3); powi(w, -2);
    }
    terminal_residual { ln(w) * exp(y); sqrt(w); }
    path_constraints { if x > y { x * u } else { sq(y) + u } <= 1.0; }
    terminal_constraints { atan2(x, w) <= 1.0; }
}

#[test]
fn every_function_of_the_language_is_emitted_right() {
    let mut rng = StdRng::seed_from_u64(11);
    for _ in 0..200 {
        let (x, y, w, u): (f64, f64, f64, f64) =
            (rng.gen_range(-0.45..0.45), rng.gen_range(-0.45..0.45), rng.gen_range(0.6..2.0), rng.gen_range(-0.45..0.45));
        // The values, against the same formulas in Rust.
        let want = [
            x.sin() * y.cos(),
            (x + u).tan(),
            x.asin(),
            (y * u).acos(),
            (x * y).atan(),
            y.atan2(w),
            u.sinh(),
            x.cosh(),
            (x * u).tanh(),
            (x - u).exp(),
            w.ln(),
            (w + x * x).sqrt(),
            (x - 0.7).abs(),
            (u * u + 1e-3).sqrt(),
            (x + u).powi(2),
            w.powf(y),
            (x + u).powi(3),
            w.powi(-2),
        ];
        let mut r = [0.0; 18];
        AllFunctions::stage_residual(&[x, y, w], &[u], &[], &mut r).unwrap();
        for (i, (got, want)) in r.iter().zip(want).enumerate() {
            assert!((got - want).abs() <= 1e-14 * (1.0 + want.abs()), "row {i}: {got} against {want}");
        }
        // The derivatives, against finite differences of the values.
        check_point::<AllFunctions>(&[x, y, w], &[u], &[]);
    }
}

ocp_runtime::ocp! {
    /// Every function of the language in the dynamics, the residuals, the
    /// general costs and the constraints (arguments kept in their domains).
    pub struct Curved;
    horizon = 3;
    state x, y, w;
    control u;
    param a;
    dynamics ode(rk4, dt = 0.1, steps = 2) {
        der(x) = tanh(u) * cos(y) + a * x;
        der(y) = sinh(x) * cosh(u) - atan2(y, w);
        der(w) = w * exp(0.1 * u) - sqrt(w + x * x);
    }
    stage_residual { sin(x) * cos(y); tan(x + u); asin(x); acos(y * u); atan(x * y); ln(w); sabs(u, 1e-3); pow(w, y); }
    terminal_residual { ln(w) * exp(y); powi(x - y, 3); }
    stage_cost { -u * y * w; sq(x * u) / w; if x > y { x * u } else { sq(y) + u }; }
    terminal_cost { -x * y * w; powi(w, -2); }
    path_constraints { sq(x) + y * u <= 1.0; abs(x - 0.7) * w >= -5.0; }
    terminal_constraints { atan2(x, w) <= 1.0; x * y * w <= 3.0; }
}

#[test]
fn every_function_of_the_language_has_the_right_second_derivatives() {
    let mut rng = StdRng::seed_from_u64(5);
    for _ in 0..100 {
        let x = [rng.gen_range(-0.45..0.45), rng.gen_range(-0.45..0.45), rng.gen_range(0.6..2.0)];
        let u = [rng.gen_range(-0.45..0.45)];
        let p = [rng.gen_range(-1.0..1.0)];
        check_hessians::<Curved>(&x, &u, &p, &mut rng);
    }
    const { assert!(Curved::HAS_STAGE_COST && Curved::HAS_TERMINAL_COST) };
    // The costs are the sums of their rows.
    let (x, u) = ([0.3, -0.2, 1.5], [0.4]);
    let mut v = [0.0];
    Curved::stage_cost(&x, &u, &[0.0], &mut v).unwrap();
    let want = -0.4 * -0.2 * 1.5 + (0.3f64 * 0.4).powi(2) / 1.5 + 0.3 * 0.4;
    assert!((v[0] - want).abs() < 1e-14, "{} against {want}", v[0]);
}
