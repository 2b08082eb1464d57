"""IPOPT reference (CasADi) for the cart-pole swing-up of
tests/tests/cart_pole.rs: the same dynamics (RK4, two steps per interval
of 0.05 s), cost, bounds, from the same naive guess (every state at x0,
hanging; zero force). Writes references/cart_pole.json.

    pip install casadi==3.8.2 && python3 references/cart_pole.py
"""
import math
import casadi as ca
from ipopt_common import header, integrate, solve, write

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


def step(x, u):
    return integrate(f, x, u, DT, STEPS)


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
opti.set_initial(X, ca.repmat(ca.DM(X0), 1, N + 1))
opti.set_initial(U, 0)
out = {**header("cart-pole swing-up (tests/tests/cart_pole.rs)"), **solve(opti, X, U, cost)}
write(out, __file__)
print(out["status"], out["iterations"], out["objective"])
