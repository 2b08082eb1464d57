"""The hanging chain of `benches/src/bin/chain_latency.rs`, solved by acados.

The same RTI problem as ours: the chain of MASSES masses (states: positions
of masses 1..n-1, then velocities of the free ones, as `hanging_chain!`
lays them out), RK4 with 2 steps of 0.025 s per 0.05 s stage, least-squares
weights 25 / 1 / 0.01 (terminal ten times), controls in [-1, 1]. Gauss-Newton
SQP_RTI with PARTIAL_CONDENSING_HPIPM; the same closed loop (true-state
feedback, the same RK4 as the plant, the same shift of the guess). Prints
the medians of acados's own timers (each step's fastest over REPEATS runs)
in the lines `chain_latency` prints, and writes the controls applied.

    python acados_chain.py MASSES HORIZON STEPS REPEATS CONTROLS_CSV

Run by `benches/compare_acados.sh`, which installs acados and sets the
environment its code generation needs.
"""

import sys

import casadi as ca
import numpy as np
from acados_template import AcadosModel, AcadosOcp, AcadosOcpSolver

REST, STIFF, MASS, G = 0.033, 1.0, 0.033, 9.81
DT, SUBSTEPS = 0.05, 2
START_END, TARGET_END = (0.5, 0.0, 0.0), (1.0, 0.0, 0.2)


def chain_line(n, end):
    links = n - 1
    x = np.zeros(6 * n - 9)
    for c in range(3):
        for j in range(links):
            x[c * links + j] = end[c] * (j + 1) / links
    return x


def chain_ode(n):
    np_, nv = n - 1, n - 2
    x = ca.SX.sym("x", 3 * np_ + 3 * nv)
    u = ca.SX.sym("u", 3)
    p = [ca.vertcat(x[i], x[np_ + i], x[2 * np_ + i]) for i in range(np_)]
    v = [ca.vertcat(x[3 * np_ + i], x[3 * np_ + nv + i], x[3 * np_ + 2 * nv + i]) for i in range(nv)]
    gz = ca.vertcat(0, 0, G)

    def spring(d):
        return STIFF * (1 - REST / ca.sqrt(ca.sumsqr(d)))

    dp, dv = [], []
    for i in range(nv):
        below = p[i] - (p[i - 1] if i > 0 else 0)
        above = p[i + 1] - p[i]
        dp.append(v[i])
        dv.append((spring(above) * above - spring(below) * below) / MASS - gz)
    dp.append(u)
    comp = lambda vs, c: [e[c] for e in vs]  # noqa: E731
    xdot = ca.vertcat(*(comp(dp, 0) + comp(dp, 1) + comp(dp, 2) + comp(dv, 0) + comp(dv, 1) + comp(dv, 2)))
    return x, u, xdot


def rk4(x, u, xdot):
    f = ca.Function("f", [x, u], [xdot])
    h = DT / SUBSTEPS
    xs = x
    for _ in range(SUBSTEPS):
        k1 = f(xs, u)
        k2 = f(xs + h / 2 * k1, u)
        k3 = f(xs + h / 2 * k2, u)
        k4 = f(xs + h * k3, u)
        xs = xs + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("plant", [x, u], [xs])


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
    o.sim_method_num_steps = SUBSTEPS
    o.nlp_solver_type = "SQP_RTI"
    o.hessian_approx = "GAUSS_NEWTON"
    o.qp_solver = "PARTIAL_CONDENSING_HPIPM"
    o.print_level = 0
    return AcadosOcpSolver(ocp, json_file=f"{model.name}.json", verbose=False), rk4(x, u, xdot), nx


def closed_loop(s, plant, n, horizon, steps, nx):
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
        run = closed_loop(s, plant, n, horizon, steps, nx)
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
