//! The smallest model whose simulation overflows: a state that squares
//! itself, `next(p) = p^2 + a`, with a free control. The tests of bad
//! input, termination and globalization start it from large states.

use ocp_runtime::ocp;

ocp! {
    /// `next(p) = p^2 + a`: simulated from 10 it overflows within a dozen
    /// stages under any control, and from `p_0 = 3` the zero guess has a
    /// defect of 9 at stage 0 and a cost flat at every later one.
    pub struct Squaring;
    horizon = 5;
    state p;
    control a;
    dynamics discrete { next(p) = sq(p) + a; }
    stage_residual { p; a; }
    terminal_residual { p; }
}
