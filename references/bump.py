"""IPOPT reference (CasADi) for the point mass past a bump of
tests/tests/saddle.rs (generated_examples::models::bump::Bump): the same
dynamics (a double integrator in the plane, RK4, one step per interval of
0.1 s), cost (least squares towards rest at (1, 0) plus the bump
2 exp(-4 |p|^2)), bounds. From the naive guess (every state at the start,
zero control), on the bump's line, and from a guess off it (sideways
control 0.5), which reaches the minimum. Writes references/bump.json.

    pip install casadi==3.8.2 && python3 references/bump.py
"""
import casadi as ca
from ipopt_common import header, integrate, solve, write

N, DT, STEPS = 20, 0.1, 1
X0 = [-1.0, 0.0, 0.0, 0.0]
W = [0.1, 0.1, 0.01, 0.01, 0.01, 0.01]
W_N = [100.0, 100.0, 10.0, 10.0]
REF = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]


def f(x, u):
    return ca.vertcat(x[2], x[3], u[0], u[1])


def solve_bump(uy_guess):
    opti = ca.Opti()
    X = opti.variable(4, N + 1)
    U = opti.variable(2, N)
    cost = 0
    for k in range(N):
        r = ca.vertcat(X[:, k], U[:, k])
        cost += sum(W[i] * (r[i] - REF[i]) ** 2 for i in range(6))
        cost += 2.0 * ca.exp(-4.0 * (X[0, k] ** 2 + X[1, k] ** 2))
        opti.subject_to(X[:, k + 1] == integrate(f, X[:, k], U[:, k], DT, STEPS))
        opti.subject_to(opti.bounded(-4.0, U[:, k], 4.0))
    cost += sum(W_N[i] * (X[i, N] - REF[i]) ** 2 for i in range(4))
    opti.subject_to(X[:, 0] == ca.DM(X0))
    opti.set_initial(X, ca.repmat(ca.DM(X0), 1, N + 1))
    opti.set_initial(U, 0)
    opti.set_initial(U[1, :], uy_guess)
    out = solve(opti, X, U, cost)
    print(uy_guess, out["status"], out["iterations"], out["objective"])
    return out


out = header("point mass past a bump (tests/tests/saddle.rs)")
out["line"] = solve_bump(0.0)
out["round"] = solve_bump(0.5)
write(out, __file__)
