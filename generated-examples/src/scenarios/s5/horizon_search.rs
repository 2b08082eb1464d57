//! Section 3.6.2-3.6.3 by computation: the scaled value `V_N(x0) / l*(x0)`
//! over the horizon (Fig. 3.8, right) and the shortest horizon whose closed
//! loop satisfies the relaxed Lyapunov inequality down to a tolerance
//! (Fig. 3.9, right).

use super::{run, scaled_open_loop_values, Cost, S5Config, S5Result, StepMode};
use ocp_runtime::SolverError;

/// Every solve here has its weights divided by `l*` (of the start, or of
/// `x(n)` in a closed loop: [`S5Config::relative_tolerance`]) and stops at
/// this KKT tolerance. Starts `(0, y0, 0)` are tiny for small `y0` (`V ~
/// 1e-9` at `y0 = 1e-5`): an absolute tolerance of 1e-8 accepts a first
/// guess there, and `V_N` then even decreases with `N`.
pub const RELATIVE_KKT: f64 = 1e-8;

/// A Fig. 3.8/3.9 problem from `(0, y0, 0)`.
pub fn on_y_axis(cost: Cost, y0: f64, horizon: usize) -> S5Config {
    let mut c = S5Config::figure_3_7(cost);
    c.x0 = [0.0, y0, 0.0];
    c.horizon = horizon;
    c.kkt_tolerance = RELATIVE_KKT;
    c.relative_tolerance = true;
    c
}

/// `V_N(x0) / l*(x0)` for `x0 = (0, y0, 0)` and each horizon in `horizons`.
/// (see [`scaled_open_loop_values`]).
pub fn scaled_values(cost: Cost, y0: f64, horizons: &[usize]) -> Result<Vec<(usize, f64)>, SolverError> {
    scaled_open_loop_values(&on_y_axis(cost, y0, 2), horizons)
}

/// Whether a closed loop satisfies (3.10) numerically: every step up to
/// the first with `V <= target` converged, and `V` decreased strictly at
/// each of them.
pub fn decreases_to(r: &S5Result, target: f64) -> bool {
    let Some(end) = r.values.iter().position(|&v| v <= target) else { return false };
    r.converged[..=end].iter().all(|&c| c) && r.values[..=end].windows(2).all(|w| w[1] < w[0])
}

/// The outcome of one start's search.
#[derive(Clone, Debug)]
pub struct HorizonSearch {
    /// `y0` of the start `(0, y0, 0)`.
    pub y0: f64,
    /// The shortest horizon that passed, if any did.
    pub horizon: Option<usize>,
    /// The closed loop at that horizon (empty if none passed).
    pub closed_loop: S5Result,
    /// Horizons tried.
    pub tried: usize,
}

/// Section 3.6.3: the shortest `N` in `horizons` whose closed loop from
/// `(0, y0, 0)` (quartic cost, each step converged to [`RELATIVE_KKT`])
/// [`decreases_to`] `target` within `steps` steps.
pub fn numerical_horizon(
    y0: f64,
    horizons: impl IntoIterator<Item = usize>,
    target: f64,
    steps: usize,
) -> Result<HorizonSearch, SolverError> {
    let mut out = HorizonSearch { y0, horizon: None, closed_loop: S5Result::default(), tried: 0 };
    for n in horizons {
        let mut c = on_y_axis(Cost::Quartic, y0, n);
        c.steps = steps;
        c.mode = StepMode::Converged;
        out.tried += 1;
        let r = run(&c)?;
        if decreases_to(&r, target) {
            out.horizon = Some(n);
            out.closed_loop = r;
            break;
        }
    }
    Ok(out)
}
