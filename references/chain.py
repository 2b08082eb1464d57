"""IPOPT reference (CasADi) for the hanging chains of tests/tests/chain.rs
(generated_examples::models::chain): n = 3, 4, 5 and 7 masses joined by springs,
the first fixed at the origin, the last moved by its velocity. The same
dynamics (RK4, two steps per interval of 0.05 s), cost, bounds, from the
same naive guess (every state at the start, zero control); and the 7-mass
chain from a guess with a sideways control, which reaches the minimum
where the naive guess reaches a saddle. Writes
references/chain.json, one entry per number of masses.

    pip install casadi==3.8.2 && python3 references/chain.py
"""
import casadi as ca
from ipopt_common import header, integrate, solve, write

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
    return integrate(lambda x, u: ode(n, x, u), x, u, DT, STEPS)


def solve_chain(n, uy_guess=0.0):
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
    opti.set_initial(X, ca.repmat(ca.DM(x0), 1, N + 1))
    opti.set_initial(U, 0)
    opti.set_initial(U[1, :], uy_guess)
    out = solve(opti, X, U, cost)
    print(n, uy_guess, out["status"], out["iterations"], out["objective"])
    return out


if __name__ == "__main__":  # benches/acados_chain.py imports the model
    out = header("hanging chains of 3, 4, 5 and 7 masses (tests/tests/chain.rs)")
    for n in (3, 4, 5, 7):
        out[str(n)] = solve_chain(n)
    # From the naive guess, which is symmetric in y, the 7-mass chain ends
    # at a saddle: optimal among trajectories in the plane y = 0 only. A
    # guess with a sideways control leads IPOPT off that plane, to the
    # minimum (one of a mirrored pair).
    out["7-off-plane"] = solve_chain(7, uy_guess=0.1)
    write(out, __file__)
