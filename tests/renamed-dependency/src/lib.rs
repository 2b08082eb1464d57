//! The runtime depended on as `my_ocp`: with `#[ocp(crate = "my_ocp")]`
//! the generated code names it by that path, and the models work.

my_ocp::ocp! {
    #[ocp(crate = "my_ocp")]
    /// A double integrator, one control bounded.
    pub struct Renamed;
    horizon = 10;
    state p, v;
    control a;
    dynamics ode(rk4, dt = 0.1) { der(p) = v; der(v) = a; }
    stage_residual { p; v; a; }
    terminal_residual { p; v; }
    bounds { -1.0 <= a <= 1.0; }
}

my_ocp::mhe! {
    #[ocp(crate = "my_ocp")]
    /// A constant-velocity track from position readings.
    pub struct RenamedMhe;
    window = 5;
    state p, v;
    input w;
    dynamics ode(euler, dt = 0.1) { der(p) = v; der(v) = w; }
    measurement { p; }
}

#[cfg(test)]
mod tests {
    use super::*;
    use my_ocp::{Mhe, MheSettings, OcpModel, RtiSolver, SolverSettings};

    #[test]
    fn a_model_declared_under_a_renamed_runtime_solves() {
        assert_eq!((Renamed::NX, Renamed::NU, Renamed::HORIZON), (2, 1, 10));
        let mut s = RtiSolver::<Renamed>::new(SolverSettings::default()).unwrap();
        s.set_weights_diagonal(&[1.0, 1.0, 0.1]).unwrap();
        let report = s.solve(&[1.0, 0.0]).unwrap();
        assert!(report.converged, "{report:?}");
        assert!(s.control()[0] < 0.0, "pushes back towards the origin: {:?}", s.control());
    }

    #[test]
    fn an_estimator_declared_under_a_renamed_runtime_updates() {
        let mut mhe = Mhe::<RenamedMhe>::new(MheSettings::default(), &[10.0], &[1.0]).unwrap();
        mhe.initialize(&[0.0, 0.0], &[1.0, 0.0, 0.0, 1.0]).unwrap();
        mhe.update(Some(&[0.1]), None).unwrap();
        assert!(mhe.estimate()[0] > 0.0, "moves towards the reading: {:?}", mhe.estimate());
    }
}
