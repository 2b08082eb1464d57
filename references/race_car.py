"""IPOPT reference (CasADi) for the race car of tests/tests/race_car.rs
(generated_examples::models::gallery::RaceCar): a kinematic bicycle in a
winding track's curvilinear coordinates, kept within 0.3 m of the centre
line (stages 1..N), tracking a progress of 3 m/s. The same dynamics (RK4,
two steps per interval of 0.05 s), cost, bounds, from the same naive guess
(every state at x0, zero controls). Writes references/race_car.json.

    pip install casadi==3.8.2 && python3 references/race_car.py
"""
import casadi as ca
from ipopt_common import header, integrate, solve, write

N, DT, STEPS = 40, 0.05, 2
WHEELBASE, HALF_WIDTH = 0.3, 0.3
X0 = [0.0, 0.1, 0.0, 1.0]
W = [1.0, 1.0, 0.1, 0.1, 0.01, 1.0]   # s, n, alpha, v, a, delta
WN = [10.0, 10.0, 1.0, 1.0]


def f(x, u):
    s, n, alpha, v = x[0], x[1], x[2], x[3]
    kappa = 0.5 * ca.sin(0.5 * s)
    sdot = v * ca.cos(alpha) / (1 - n * kappa)
    return ca.vertcat(sdot, v * ca.sin(alpha), v * ca.tan(u[1]) / WHEELBASE - kappa * sdot, u[0])


opti = ca.Opti()
X = opti.variable(4, N + 1)
U = opti.variable(2, N)
cost = 0
for k in range(N):
    ref = [3.0 * DT * k, 0.0, 0.0, 3.0, 0.0, 0.0]
    r = ca.vertcat(X[:, k], U[:, k])
    cost += sum(W[i] * (r[i] - ref[i]) ** 2 for i in range(6))
    opti.subject_to(X[:, k + 1] == integrate(f, X[:, k], U[:, k], DT, STEPS))
    opti.subject_to(opti.bounded(-4.0, U[0, k], 2.0))
    opti.subject_to(opti.bounded(-0.5, U[1, k], 0.5))
    opti.subject_to(opti.bounded(-HALF_WIDTH, X[1, k + 1], HALF_WIDTH))
ref_n = [3.0 * DT * N, 0.0, 0.0, 3.0]
cost += sum(WN[i] * (X[i, N] - ref_n[i]) ** 2 for i in range(4))
opti.subject_to(X[:, 0] == ca.DM(X0))
opti.set_initial(X, ca.repmat(ca.DM(X0), 1, N + 1))
opti.set_initial(U, 0)
out = {**header("race car on a winding track (tests/tests/race_car.rs)"), **solve(opti, X, U, cost)}
write(out, __file__)
print(out["status"], out["iterations"], out["objective"])
