"""IPOPT reference (CasADi) for the hanging chains of tests/tests/chain.rs
(generated_examples::models::chain): n = 3, 4, 5 masses joined by springs,
the first fixed at the origin, the last moved by its velocity. The same
dynamics (RK4, two steps per interval of 0.05 s), cost, bounds, from the
same naive guess (every state at the start, zero control). Writes
references/chain.json, one entry per number of masses.

    pip install casadi==3.8.2 && python3 references/chain.py
"""
import json
import casadi as ca

N, DT, STEPS = 40, 0.05, 2
REST, STIFF, MASS, G = 0.033, 1.0, 0.033, 9.81
START_END, TARGET_END = [0.5, 0.0, 0.0], [1.0, 0.0, 0.2]


def line(n, end):
    links = n - 1
    x = [0.0] * (6 * n - 9)
    for c in range(3):
        for j in range(links):
            x[c * links + j] = end[c] * (j + 1) / links
    return x


def ode(n, x, u):
    links = n - 1
    p = [ca.vertcat(x[j], x[links + j], x[2 * links + j]) for j in range(links)]
    free = n - 2
    v = [ca.vertcat(x[3 * links + i], x[3 * links + free + i], x[3 * links + 2 * free + i]) for i in range(free)]
    def force(a, b):
        d = b - a
        return STIFF * (1 - REST / ca.sqrt(ca.sumsqr(d))) * d
    acc = []
    for i in range(free):
        prev = ca.DM.zeros(3) if i == 0 else p[i - 1]
        a = (force(p[i], p[i + 1]) - force(prev, p[i])) / MASS - ca.vertcat(0, 0, G)
        acc.append(a)
    dp = v + [u]
    xdot = [dp[j][c] for c in range(3) for j in range(links)]
    xdot += [acc[i][c] for c in range(3) for i in range(free)]
    return ca.vertcat(*xdot)


def step(n, x, u):
    h = DT / STEPS
    for _ in range(STEPS):
        k1 = ode(n, x, u)
        k2 = ode(n, x + h / 2 * k1, u)
        k3 = ode(n, x + h / 2 * k2, u)
        k4 = ode(n, x + h * k3, u)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def solve(n):
    nx = 6 * n - 9
    npos, nvel = 3 * (n - 1), 3 * (n - 2)
    w = [25.0] * npos + [1.0] * nvel
    x0, target = line(n, START_END), line(n, TARGET_END)
    opti = ca.Opti()
    X = opti.variable(nx, N + 1)
    U = opti.variable(3, N)
    cost = 0
    for k in range(N):
        cost += sum(w[i] * (X[i, k] - target[i]) ** 2 for i in range(nx)) + 0.01 * ca.sumsqr(U[:, k])
        opti.subject_to(X[:, k + 1] == step(n, X[:, k], U[:, k]))
        opti.subject_to(opti.bounded(-1, U[:, k], 1))
    cost += sum(10 * w[i] * (X[i, N] - target[i]) ** 2 for i in range(nx))
    opti.subject_to(X[:, 0] == ca.DM(x0))
    opti.minimize(cost)
    opti.set_initial(X, ca.repmat(ca.DM(x0), 1, N + 1))
    opti.set_initial(U, 0)
    opti.solver("ipopt", {"print_time": False}, {"tol": 1e-10, "print_level": 0, "max_iter": 3000})
    sol = opti.solve()
    stats = sol.stats()
    print(n, stats["return_status"], stats["iter_count"], float(sol.value(cost)))
    return {
        "iterations": stats["iter_count"],
        "status": stats["return_status"],
        "objective": float(sol.value(cost)),
        "x": sol.value(X).T.tolist(),
        "u": sol.value(U).T.tolist(),
    }


out = {
    "problem": "hanging chains of 3, 4, 5 masses (tests/tests/chain.rs)",
    "solver": "IPOPT " + ca.__version__ + " via CasADi, tol 1e-10, naive guess",
}
for n in (3, 4, 5):
    out[str(n)] = solve(n)
with open(__file__.replace(".py", ".json"), "w") as fh:
    json.dump(out, fh, indent=1)
