"""IPOPT reference (CasADi) for the quadrotor of tests/tests/quadrotor.rs
(generated_examples::models::gallery::Quadrotor): a rigid body with an
attitude quaternion and four rotor thrusts, flown from hover at the origin
to hover at (1, 1, 0.5). The same dynamics (RK4, one step per interval of
0.05 s), cost, bounds, from the same naive guess (every state at x0, zero
thrust). Writes references/quadrotor.json.

    pip install casadi==3.8.2 && python3 references/quadrotor.py
"""
import casadi as ca
from ipopt_common import header, integrate, solve, write

N, DT, STEPS = 40, 0.05, 1
MASS, G, ARM, C = 0.5, 9.81, 0.17, 0.01
J = [3.2e-3, 3.2e-3, 5.5e-3]
HOVER = MASS * G / 4
X0 = [0.0] * 6 + [1.0] + [0.0] * 6
W = [10.0] * 3 + [1.0] * 6 + [0.1] * 3 + [0.1] * 4   # p, v, q vector part, w, thrusts
WN = [10 * w for w in W[:12]]
REF = [1.0, 1.0, 0.5] + [0.0] * 9 + [HOVER] * 4


def f(x, t):
    vx, vy, vz = x[3], x[4], x[5]
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    wx, wy, wz = x[10], x[11], x[12]
    thrust = t[0] + t[1] + t[2] + t[3]
    return ca.vertcat(
        vx, vy, vz,
        2 * (qw * qy + qx * qz) * thrust / MASS,
        2 * (qy * qz - qw * qx) * thrust / MASS,
        (qw * qw - qx * qx - qy * qy + qz * qz) * thrust / MASS - G,
        -0.5 * (qx * wx + qy * wy + qz * wz),
        0.5 * (qw * wx + qy * wz - qz * wy),
        0.5 * (qw * wy + qz * wx - qx * wz),
        0.5 * (qw * wz + qx * wy - qy * wx),
        (ARM * (t[1] - t[3]) - (J[2] - J[1]) * wy * wz) / J[0],
        (ARM * (t[2] - t[0]) - (J[0] - J[2]) * wz * wx) / J[1],
        (C * (t[0] - t[1] + t[2] - t[3]) - (J[1] - J[0]) * wx * wy) / J[2],
    )


def residual(x, t):
    """The stage residual's rows: every state but qw, then the thrusts."""
    return ca.vertcat(x[0:6], x[7:13], t)


opti = ca.Opti()
X = opti.variable(13, N + 1)
U = opti.variable(4, N)
cost = 0
for k in range(N):
    r = residual(X[:, k], U[:, k])
    cost += sum(W[i] * (r[i] - REF[i]) ** 2 for i in range(16))
    opti.subject_to(X[:, k + 1] == integrate(f, X[:, k], U[:, k], DT, STEPS))
    opti.subject_to(opti.bounded(0.0, U[:, k], 3.0))
rn = residual(X[:, N], ca.DM.zeros(4))
cost += sum(WN[i] * (rn[i] - REF[i]) ** 2 for i in range(12))
opti.subject_to(X[:, 0] == ca.DM(X0))
opti.set_initial(X, ca.repmat(ca.DM(X0), 1, N + 1))
opti.set_initial(U, 0)
out = {**header("quadrotor, hover to hover (tests/tests/quadrotor.rs)"), **solve(opti, X, U, cost)}
write(out, __file__)
print(out["status"], out["iterations"], out["objective"])
