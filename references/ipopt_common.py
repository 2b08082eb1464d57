"""What the IPOPT reference scripts share: the RK4 integrator as the
macro's `ode(rk4, dt, steps)` discretizes, and the solve-and-record step."""
import json
import casadi as ca


def integrate(f, x, u, dt, steps):
    """`steps` classic Runge-Kutta steps of `xdot = f(x, u)` over `dt`."""
    h = dt / steps
    for _ in range(steps):
        k1 = f(x, u)
        k2 = f(x + h / 2 * k1, u)
        k3 = f(x + h / 2 * k2, u)
        k4 = f(x + h * k3, u)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def solve(opti, X, U, cost, max_iter=3000):
    """Solves `opti` with IPOPT at tol 1e-10; its outcome and trajectories."""
    opti.minimize(cost)
    opti.solver("ipopt", {"print_time": False}, {"tol": 1e-10, "print_level": 0, "max_iter": max_iter, "bound_relax_factor": 0.0})
    sol = opti.solve()
    stats = sol.stats()
    u = sol.value(U)
    return {
        "iterations": stats["iter_count"],
        "status": stats["return_status"],
        "objective": float(sol.value(cost)),
        "x": sol.value(X).T.tolist(),
        "u": [[v] for v in u.tolist()] if U.shape[0] == 1 else u.T.tolist(),
    }


def write(out, script):
    """Writes `out` next to `script`, as JSON of the same name."""
    with open(script.replace(".py", ".json"), "w") as fh:
        json.dump(out, fh, indent=1)


def header(problem):
    return {"problem": problem, "solver": "IPOPT " + ca.__version__ + " via CasADi, tol 1e-10, naive guess"}
