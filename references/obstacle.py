"""IPOPT reference (CasADi) for the unicycle passing a hard circular obstacle
declared in tests/tests/obstacle.rs: the same dynamics (RK4, one step per
interval of 0.1 s), cost, bounds and constraint, from the same naive guess
(every state at x0, zero controls). Writes references/obstacle.json.

    pip install casadi==3.8.2 && python3 references/obstacle.py
"""
import casadi as ca
from ipopt_common import header, integrate, solve, write

N, DT = 30, 0.1
X0 = [0.0, 0.0, 0.0]
TARGET = [3.0, 0.0, 0.0]
OBS, R = (1.5, 0.05), 0.5
W = [1.0, 1.0, 0.1, 0.1, 0.1]   # stage residual x, y, theta, v, w
WN = [10.0, 10.0, 1.0]          # terminal residual x, y, theta


def f(x, u):
    return ca.vertcat(u[0] * ca.cos(x[2]), u[0] * ca.sin(x[2]), u[1])


def rk4(x, u, h):
    return integrate(f, x, u, h, 1)


opti = ca.Opti()
X = opti.variable(3, N + 1)
U = opti.variable(2, N)
cost = 0
for k in range(N):
    r = ca.vertcat(X[0, k] - TARGET[0], X[1, k] - TARGET[1], X[2, k] - TARGET[2], U[0, k], U[1, k])
    cost += sum(W[i] * r[i] ** 2 for i in range(5))
    opti.subject_to(X[:, k + 1] == rk4(X[:, k], U[:, k], DT))
    opti.subject_to(opti.bounded(-1.0, U[0, k], 1.0))
    opti.subject_to(opti.bounded(-2.0, U[1, k], 2.0))
for k in range(1, N + 1):
    opti.subject_to((X[0, k] - OBS[0]) ** 2 + (X[1, k] - OBS[1]) ** 2 >= R ** 2)
rn = X[:, N] - ca.DM(TARGET)
cost += sum(WN[i] * rn[i] ** 2 for i in range(3))
opti.subject_to(X[:, 0] == ca.DM(X0))
opti.set_initial(X, ca.repmat(ca.DM(X0), 1, N + 1))
opti.set_initial(U, 0)
out = {**header("unicycle past a hard circular obstacle (tests/tests/obstacle.rs)"), **solve(opti, X, U, cost)}
write(out, __file__)
print(out["status"], out["iterations"], out["objective"])
