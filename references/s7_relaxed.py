"""IPOPT reference (CasADi) for S7's relaxed OCP
(generated_examples::models::GridRobotRelaxed), on robot-steps of the
N = 9 runs that our SQP once left short of its tolerance
(tests/tests/s7_relaxed.rs). The same Euler model, quartic cost (5.4) of
stages 0..N-1, bounds, and squircle rows at stages 1..N, each softened by
its own slack s >= 0 with the penalty 1e4 s + 1e2 s^2 (stage 0's rows
read only the fixed initial state and change no solution). Reads the
problems and our guesses from references/s7_relaxed_cases.json, solves
from those guesses, and writes references/s7_relaxed.json.

    pip install casadi==3.8.2 && python3 references/s7_relaxed.py
"""
import json
import os
import casadi as ca

N, DT, EPS, L1, L2 = 9, 0.5, 1e-6, 1e4, 1e2
HERE = os.path.dirname(os.path.abspath(__file__))


def solve_case(case):
    opti = ca.Opti()
    X = opti.variable(3, N + 1)
    U = opti.variable(2, N)
    S = opti.variable(3, N + 1)
    P = case["params"]
    cost = 0
    for k in range(N):
        xr, yr, thr = P[k][:3]
        cost += (X[0, k] - xr) ** 4 + 25 * (X[1, k] - yr) ** 2 + (X[2, k] - thr) ** 4 + 0.2 * U[0, k] ** 4 + 0.2 * U[1, k] ** 4
        step = ca.vertcat(U[0, k] * ca.cos(X[2, k]), U[0, k] * ca.sin(X[2, k]), U[1, k])
        opti.subject_to(X[:, k + 1] == X[:, k] + DT * step)
        opti.subject_to(opti.bounded(-1.0, U[:, k], 1.0))
    for k in range(N + 1):
        opti.subject_to(opti.bounded(-6.0, X[0:2, k], 6.0))
    sabs = lambda e: ca.sqrt(e ** 2 + EPS)
    for k in range(1, N + 1):
        psi = P[k][3]
        for j in range(3):
            dx, dy = X[0, k] - P[k][4 + j], X[1, k] - P[k][7 + j]
            r = ca.sqrt(dx ** 2 + dy ** 2 + EPS)
            opti.subject_to(psi * ca.sqrt((sabs(dx) + sabs(dy)) / r) / 2 ** 0.75 - r <= S[j, k])
            opti.subject_to(S[j, k] >= 0)
            cost += L1 * S[j, k] + L2 * S[j, k] ** 2
    opti.subject_to(S[:, 0] == 0)
    opti.subject_to(X[:, 0] == ca.DM(case["x0"]))
    opti.set_initial(X, ca.DM(case["guess_x"]).T)
    opti.set_initial(U, ca.DM(case["guess_u"]).T)
    opti.set_initial(S, 0)
    opti.minimize(cost)
    opti.solver("ipopt", {"print_time": False}, {"tol": 1e-10, "print_level": 0, "max_iter": 3000, "bound_relax_factor": 0.0})
    sol = opti.solve()
    stats = sol.stats()
    slack = float(ca.mmax(sol.value(S)))
    print(case["dump"], stats["return_status"], stats["iter_count"], float(sol.value(cost)), "largest slack", slack)
    return {
        "iterations": stats["iter_count"],
        "status": stats["return_status"],
        "objective": float(sol.value(cost)),
        "largest_slack": slack,
        "x": sol.value(X).T.tolist(),
        "u": sol.value(U).T.tolist(),
    }


with open(os.path.join(HERE, "s7_relaxed_cases.json")) as fh:
    cases = json.load(fh)["cases"]
out = {"problem": "S7's relaxed OCP (GridRobotRelaxed)", "solver": "IPOPT " + ca.__version__ + " via CasADi, tol 1e-10, from our guess"}
for c in cases:
    out[c["dump"].replace(".json", "")] = solve_case(c)
with open(os.path.join(HERE, "s7_relaxed.json"), "w") as fh:
    json.dump(out, fh, indent=1)
