"""IPOPT reference (CasADi) for the cart-pole swing-up of
tests/tests/cart_pole.rs: the same dynamics (RK4, two steps per interval
of 0.05 s), cost, bounds, from the same naive guess (every state at x0,
hanging; zero force). Writes references/cart_pole.json.

    pip install casadi==3.8.2 && python3 references/cart_pole.py
"""
import json
import math
import casadi as ca

N, DT, STEPS = 40, 0.05, 2
MC, MP, L, G = 1.0, 0.1, 0.8, 9.81
X0 = [0.0, math.pi, 0.0, 0.0]
W = [10.0, 10.0, 0.1, 0.1, 0.01]     # stage residual p, theta, v, omega, F
WN = [100.0, 100.0, 10.0, 10.0]      # terminal residual
FMAX = 20.0


def f(x, u):
    s, c = ca.sin(x[1]), ca.cos(x[1])
    den = MC + MP - MP * c * c
    dv = (-MP * L * s * x[3] ** 2 + MP * G * c * s + u[0]) / den
    dw = (-MP * L * c * s * x[3] ** 2 + u[0] * c + (MC + MP) * G * s) / (L * den)
    return ca.vertcat(x[2], x[3], dv, dw)


def rk4(x, u, h):
    k1 = f(x, u)
    k2 = f(x + h / 2 * k1, u)
    k3 = f(x + h / 2 * k2, u)
    k4 = f(x + h * k3, u)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def step(x, u):
    for _ in range(STEPS):
        x = rk4(x, u, DT / STEPS)
    return x


opti = ca.Opti()
X = opti.variable(4, N + 1)
U = opti.variable(1, N)
cost = 0
for k in range(N):
    r = ca.vertcat(X[:, k], U[0, k])
    cost += sum(W[i] * r[i] ** 2 for i in range(5))
    opti.subject_to(X[:, k + 1] == step(X[:, k], U[:, k]))
    opti.subject_to(opti.bounded(-FMAX, U[0, k], FMAX))
cost += sum(WN[i] * X[i, N] ** 2 for i in range(4))
opti.subject_to(X[:, 0] == ca.DM(X0))
opti.minimize(cost)
opti.set_initial(X, ca.repmat(ca.DM(X0), 1, N + 1))
opti.set_initial(U, 0)
opti.solver("ipopt", {"print_time": False}, {"tol": 1e-10, "print_level": 0, "max_iter": 3000})
sol = opti.solve()
stats = sol.stats()
out = {
    "problem": "cart-pole swing-up (tests/tests/cart_pole.rs)",
    "solver": "IPOPT " + ca.__version__ + " via CasADi, tol 1e-10, naive guess",
    "iterations": stats["iter_count"],
    "status": stats["return_status"],
    "objective": float(sol.value(cost)),
    "x": sol.value(X).T.tolist(),
    "u": [[v] for v in sol.value(U).tolist()],
}
with open(__file__.replace(".py", ".json"), "w") as fh:
    json.dump(out, fh, indent=1)
print(out["status"], out["iterations"], out["objective"])
