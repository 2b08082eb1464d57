"""IPOPT reference (CasADi) for the economic reactor of tests/tests/cstr.rs
(generated_examples::models::gallery::Cstr): an isothermal van de Vusse
CSTR (A -> B -> C, 2A -> D) whose feed rate is chosen to make B, a cost
that is not least squares. The same dynamics (RK4, two steps per interval
of 0.005 h), cost, bounds (states at stages 1..N), from the same naive
guess (every state at x0, the feed at its lower bound). Writes
references/cstr.json.

    pip install casadi==3.8.2 && python3 references/cstr.py
"""
import casadi as ca
from ipopt_common import header, integrate, solve, write

N, DT, STEPS = 40, 0.005, 2
K1, K2, K3, CAF = 50.0, 100.0, 10.0, 10.0
X0 = [1.0, 0.5]
W_F = 1e-4          # stage residual f (a small price on the feed)
PRICE_N = 0.05      # terminal value of the B in the tank
F_LO, F_HI = 5.0, 150.0


def f(x, u):
    ca_, cb = x[0], x[1]
    return ca.vertcat(u[0] * (CAF - ca_) - K1 * ca_ - K3 * ca_ ** 2, -u[0] * cb + K1 * ca_ - K2 * cb)


def step(x, u):
    return integrate(f, x, u, DT, STEPS)


opti = ca.Opti()
X = opti.variable(2, N + 1)
U = opti.variable(1, N)
cost = 0
for k in range(N):
    cost += W_F * U[0, k] ** 2 - DT * U[0, k] * X[1, k]
    opti.subject_to(X[:, k + 1] == step(X[:, k], U[:, k]))
    opti.subject_to(opti.bounded(F_LO, U[0, k], F_HI))
    opti.subject_to(opti.bounded(0.0, X[:, k + 1], CAF))
cost += -PRICE_N * X[1, N]
opti.subject_to(X[:, 0] == ca.DM(X0))
opti.set_initial(X, ca.repmat(ca.DM(X0), 1, N + 1))
opti.set_initial(U, F_LO)
out = {**header("economic van de Vusse CSTR (tests/tests/cstr.rs)"), **solve(opti, X, U, cost)}
write(out, __file__)
print(out["status"], out["iterations"], out["objective"])
