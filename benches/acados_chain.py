"""The hanging chain of `benches/src/bin/chain_latency.rs`, solved by acados.

The same RTI problem as ours: the chain of MASSES masses (the model of
references/chain.py, which the IPOPT references use: positions of masses
1..n-1, then velocities of the free ones, as `hanging_chain!` lays them
out), RK4 with 2 steps of 0.025 s per 0.05 s stage, least-squares
weights 25 / 1 / 0.01 (terminal ten times), controls in [-1, 1]. Gauss-Newton
SQP_RTI with PARTIAL_CONDENSING_HPIPM; the same closed loop (true-state
feedback, the same RK4 as the plant, the same shift of the guess). Prints
the medians of acados's own timers (each step's fastest over REPEATS runs)
in the lines `chain_latency` prints, and writes the controls applied.

    python acados_chain.py MASSES HORIZON STEPS REPEATS CONTROLS_CSV

Run by `benches/compare_acados.sh`, which installs acados and sets the
environment its code generation needs.
"""

import os
import sys

import casadi as ca
import numpy as np
from acados_template import AcadosModel, AcadosOcp, AcadosOcpSolver

# The model as references/chain.py writes it for the IPOPT references.
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "references"))
from chain import DT, START_END, STEPS, TARGET_END, line, ode  # noqa: E402
from ipopt_common import integrate  # noqa: E402


def chain_line(n, end):
    return np.array(line(n, end))


def chain_ode(n):
    nx = 6 * n - 9
    x, u = ca.SX.sym("x", nx), ca.SX.sym("u", 3)
    return x, u, ode(n, x, u)


def rk4(n, x, u):
    return ca.Function("plant", [x, u], [integrate(lambda x, u: ode(n, x, u), x, u, DT, STEPS)])


def solver(n, horizon):
    x, u, xdot = chain_ode(n)
    nx = x.shape[0]
    model = AcadosModel()
    model.name = f"chain{n}_n{horizon}"
    model.x, model.u, model.f_expl_expr = x, u, xdot
    model.xdot = ca.SX.sym("xdot", nx)
    model.f_impl_expr = model.xdot - xdot
    ocp = AcadosOcp()
    ocp.model = model
    ocp.dims.N = horizon
    ny = nx + 3
    w = np.concatenate([np.full(3 * (n - 1), 25.0), np.full(3 * (n - 2), 1.0), np.full(3, 0.01)])
    ocp.cost.cost_type = ocp.cost.cost_type_e = "LINEAR_LS"
    # This acados scales each stage's cost by its time step (not the
    # terminal one): divided by it here, the problem is ours.
    ocp.cost.W = np.diag(w) / DT
    ocp.cost.W_e = np.diag(10 * w[:nx])
    ocp.cost.Vx = np.zeros((ny, nx))
    ocp.cost.Vx[:nx, :nx] = np.eye(nx)
    ocp.cost.Vu = np.zeros((ny, 3))
    ocp.cost.Vu[nx:, :] = np.eye(3)
    ocp.cost.Vx_e = np.eye(nx)
    target = chain_line(n, TARGET_END)
    ocp.cost.yref = np.concatenate([target, np.zeros(3)])
    ocp.cost.yref_e = target
    ocp.constraints.lbu, ocp.constraints.ubu = -np.ones(3), np.ones(3)
    ocp.constraints.idxbu = np.arange(3)
    ocp.constraints.x0 = chain_line(n, START_END)
    o = ocp.solver_options
    o.tf = horizon * DT
    o.integrator_type = "ERK"
    o.sim_method_num_stages = 4
    o.sim_method_num_steps = STEPS
    o.nlp_solver_type = "SQP_RTI"
    o.hessian_approx = "GAUSS_NEWTON"
    o.qp_solver = "PARTIAL_CONDENSING_HPIPM"
    o.print_level = 0
    return AcadosOcpSolver(ocp, json_file=f"{model.name}.json", verbose=False), rk4(n, x, u), nx


def closed_loop(s, plant, n, horizon, steps):
    start = chain_line(n, START_END)
    for k in range(horizon + 1):
        s.set(k, "x", start)
    for k in range(horizon):
        s.set(k, "u", np.zeros(3))
    x = start.copy()
    prep, lin, fb, us = [], [], [], []
    for _ in range(steps):
        s.options_set("rti_phase", 1)
        s.solve()
        prep.append(s.get_stats("time_tot"))
        lin.append(s.get_stats("time_lin"))
        s.set(0, "lbx", x)
        s.set(0, "ubx", x)
        s.options_set("rti_phase", 2)
        s.solve()
        fb.append(s.get_stats("time_tot"))
        u = s.get(0, "u")
        us.append(u.copy())
        x = np.array(plant(x, u)).ravel()
        # The shift of `RtiSolver::shift`: one stage forward, the last
        # control repeated, the last state simulated from it.
        xs = [s.get(k, "x") for k in range(horizon + 1)]
        ug = [s.get(k, "u") for k in range(horizon)]
        for k in range(horizon):
            s.set(k, "x", xs[k + 1])
        for k in range(horizon - 1):
            s.set(k, "u", ug[k + 1])
        s.set(horizon, "x", np.array(plant(xs[horizon], ug[horizon - 1])).ravel())
    return np.array(prep), np.array(lin), np.array(fb), np.array(us)


def main():
    n, horizon, steps, repeats, out = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
    s, plant, nx = solver(n, horizon)
    best = None
    for _ in range(repeats):
        s.reset()
        run = closed_loop(s, plant, n, horizon, steps)
        best = run if best is None else tuple(np.minimum(b, r) for b, r in zip(best[:3], run[:3])) + (run[3],)
    prep, lin, fb, us = best
    whole = prep + fb
    med = lambda v: float(np.median(v)) * 1e6  # noqa: E731
    print(f"acados chain of {n} masses (nx {nx}, nu 3), N {horizon}, {steps} steps, per-step min over {repeats} runs")
    print(f"whole step median {med(whole):.1f} us, worst {whole.max() * 1e6:.1f} us")
    print(f"preparation median {med(prep):.1f} us (linearization {med(lin):.1f} us)")
    print(f"feedback median {med(fb):.1f} us")
    np.savetxt(out, us, delimiter=",", fmt="%.12e")


if __name__ == "__main__":
    main()
