"""IPOPT reference (CasADi) for the overhead crane of tests/tests/crane.rs
(generated_examples::models::gallery::Crane): a cart with a hoisted load,
carrying the load 2 m while lowering it from 0.5 m to 1 m below the rail,
with the swing bounded by 0.1 rad. The same dynamics (RK4, two steps per
interval of 0.1 s), cost, bounds (the state bounds on stages 1..N), from
the same naive guess (every state at x0, zero accelerations). Writes
references/crane.json.

    pip install casadi==3.8.2 && python3 references/crane.py
"""
import casadi as ca
from ipopt_common import header, integrate, solve, write

N, DT, STEPS = 40, 0.1, 2
G = 9.81
X0 = [0.0, 0.5, 0.0, 0.0, 0.0, 0.0]
W = [10.0, 10.0, 0.1, 0.1, 0.1, 0.1, 0.1]   # load x, l, vx, vl, omega, ax, al
WN = [100.0, 100.0, 1.0, 1.0, 1.0]
REF = [2.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]


def f(x, u):
    l, theta, vl, omega = x[1], x[2], x[4], x[5]
    return ca.vertcat(x[3], vl, omega, u[0], u[1], -(u[0] * ca.cos(theta) + G * ca.sin(theta) + 2 * vl * omega) / l)


def residual(x):
    """The rows both residuals share: the load's abscissa, the rope, the rates."""
    return ca.vertcat(x[0] + x[1] * ca.sin(x[2]), x[1], x[3], x[4], x[5])


opti = ca.Opti()
X = opti.variable(6, N + 1)
U = opti.variable(2, N)
cost = 0
for k in range(N):
    r = ca.vertcat(residual(X[:, k]), U[:, k])
    cost += sum(W[i] * (r[i] - REF[i]) ** 2 for i in range(7))
    opti.subject_to(X[:, k + 1] == integrate(f, X[:, k], U[:, k], DT, STEPS))
    opti.subject_to(opti.bounded(-2.0, U[0, k], 2.0))
    opti.subject_to(opti.bounded(-1.0, U[1, k], 1.0))
    opti.subject_to(opti.bounded(-0.1, X[2, k + 1], 0.1))
    opti.subject_to(opti.bounded(0.2, X[1, k + 1], 1.5))
rn = residual(X[:, N])
cost += sum(WN[i] * (rn[i] - REF[i]) ** 2 for i in range(5))
opti.subject_to(X[:, 0] == ca.DM(X0))
opti.set_initial(X, ca.repmat(ca.DM(X0), 1, N + 1))
opti.set_initial(U, 0)
out = {**header("overhead crane with a hoist (tests/tests/crane.rs)"), **solve(opti, X, U, cost)}
write(out, __file__)
print(out["status"], out["iterations"], out["objective"])
