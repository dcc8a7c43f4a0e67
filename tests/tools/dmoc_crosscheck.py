#!/usr/bin/env python3
"""Development cross-check of DMOC against CasADi + IPOPT (not run by CI; needs `pip install casadi`).

Runs `kestrel bench dmoc --random COUNT --json`, then solves every one of its problems again with
CasADi + IPOPT (MUMPS, exact Hessian, tol 1e-8) from the same straight-line guess, in the `so3xr3`
transcription written here independently of kestrel's code (src/dmoc/so3xr3.rs states the equations),
and prints both side by side. `--chapter3` solves only the chapter-3 problem (IPOPT: 96.871437).

    python3 tests/tools/dmoc_crosscheck.py [KESTREL_BINARY] [COUNT] [FIRST_SEED]
    python3 tests/tools/dmoc_crosscheck.py --chapter3
"""
import json
import statistics
import subprocess
import sys

import casadi as ca
import numpy as np

# The Hummingbird preset (src/dynamics/quadrotor.rs) and the control scale u = rpm² / 1e7.
MASS, INERTIA = 0.5, np.array([2.32e-3, 2.32e-3, 4.41e-3])
ARM, KT, KM, G, SCALE = 0.171, 6.107e-8, 2.7207e-9, 9.81, 1e7
U_LO, U_HI = 1200.0**2 / SCALE, 7800.0**2 / SCALE
HOVER = MASS * G / (4 * KT) / SCALE
PHASES = 100


def hat(w):
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]), ca.horzcat(w[2], 0, -w[0]), ca.horzcat(-w[1], w[0], 0)
    )


def cay(x):
    xh = hat(x)
    return ca.DM.eye(3) + (xh + xh @ xh / 2) * (4 / (4 + ca.dot(x, x)))


def dcay_inv(x):
    return ca.DM.eye(3) - hat(x) * 0.5 + (x @ x.T) * 0.25


def solve(goal, duration, spheres, start=(0.0, 0.0, 0.0)):
    """The so3xr3 problem rest to rest from `start` to `goal`, solved by IPOPT (SX expressions, the
    fastest CasADi offers it); returns status, objective, iterations and IPOPT's wall time."""
    n, h = PHASES, duration / PHASES
    start, goal = np.array(start, float), np.array(goal, float)
    j, j_inv = ca.DM(np.diag(INERTIA)), ca.DM(np.diag(1 / INERTIA))
    rot = [ca.SX.sym(f"R{k}", 3, 3) for k in range(n + 1)]
    pos = [ca.SX.sym(f"p{k}", 3) for k in range(n + 1)]
    omega = [ca.SX.sym(f"w{k}", 3) for k in range(n + 1)]
    vel = [ca.SX.sym(f"v{k}", 3) for k in range(n + 1)]
    u = [ca.SX.sym(f"u{k}", 4) for k in range(n)]
    g, lbg, ubg = [], [], []

    def equal(expr):
        g.append(expr)
        lbg.extend([0.0] * expr.numel())
        ubg.extend([0.0] * expr.numel())

    for k in range(n):
        w0, w1, uk = omega[k], omega[k + 1], u[k]
        thrust = KT * SCALE * ca.sum1(uk)
        torque = ca.vertcat(
            ARM * KT * SCALE * (uk[3] - uk[1]),
            ARM * KT * SCALE * (uk[2] - uk[0]),
            KM * SCALE * (uk[0] - uk[1] + uk[2] - uk[3]),
        )
        momentum = dcay_inv(w1 * h).T @ (j @ w1) - dcay_inv(-w0 * h).T @ (j @ w0) - torque * h
        equal(j_inv @ momentum)
        equal(ca.vec(rot[k + 1] - rot[k] @ cay(w1 * h)))
        accel = rot[k][:, 2] * thrust - ca.DM([0, 0, MASS * G])
        equal(vel[k + 1] - vel[k] - accel * (h / MASS))
        equal(pos[k + 1] - pos[k] - vel[k + 1] * h)
    equal(ca.vec(rot[0] - ca.DM.eye(3)))
    equal(pos[0] - start)
    equal(omega[0])
    equal(vel[0])
    equal(pos[n] - goal)
    equal(omega[n])
    equal(vel[n])
    rn = rot[n]
    equal(ca.vertcat(rn[2, 1] - rn[1, 2], rn[0, 2] - rn[2, 0], rn[1, 0] - rn[0, 1]))
    for k in range(1, n):
        for c, r in spheres:
            d = pos[k] - ca.DM(c)
            g.append(ca.dot(d, d))
            lbg.append(r * r)
            ubg.append(ca.inf)
    x = ca.vertcat(*[ca.vertcat(ca.vec(rot[k]), pos[k], omega[k], vel[k]) for k in range(n + 1)], *u)
    f = h * sum(ca.dot(uk, uk) for uk in u)
    x0, lbx, ubx = [], [], []
    for k in range(n + 1):
        x0 += list(np.eye(3).flatten(order="F")) + list(start + (goal - start) * k / n)
        x0 += [0.0] * 3 + list((goal - start) / duration)
        lbx += [-ca.inf] * 18
        ubx += [ca.inf] * 18
    x0 += [HOVER] * 4 * n
    lbx += [U_LO] * 4 * n
    ubx += [U_HI] * 4 * n
    nlp = {"x": x, "f": f, "g": ca.vertcat(*g)}
    solver = ca.nlpsol(
        "dmoc",
        "ipopt",
        nlp,
        {
            "print_time": False,
            "record_time": True,
            "ipopt": {"tol": 1e-8, "linear_solver": "mumps", "print_level": 0, "max_iter": 3000},
        },
    )
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    stats = solver.stats()
    return {
        "status": stats["return_status"],
        "objective": float(sol["f"]),
        "iterations": stats["iter_count"],
        "time_s": stats["t_wall_total"],
    }


def main():
    if "--chapter3" in sys.argv:
        spheres = [((3.3, 2.7, 3.4), 1.5), ((5.7, 6.3, 6.6), 1.5)]
        print(solve((9.0, 9.0, 10.0), 5.8, spheres))
        return
    binary = sys.argv[1] if len(sys.argv) > 1 else "target/release/kestrel"
    count = sys.argv[2] if len(sys.argv) > 2 else "100"
    first = sys.argv[3] if len(sys.argv) > 3 else "0"
    out = subprocess.run(
        [binary, "bench", "dmoc", "--random", count, "--first-seed", first, "--json"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    bench = json.loads(out)
    print("| seed | spheres | kestrel | objective | s | IPOPT | objective | iterations | s | time ratio |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    ratios, worse, missed = [], [], []
    for row in bench["rows"]:
        spheres = [(s["center"], s["radius"]) for s in row["spheres"]]
        ip = solve(row["goal"], row["duration_s"], spheres)
        ok = ip["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        ratio = row["solve_s"] / ip["time_s"]
        ratios.append(ratio)
        if ok and row["status"] != "solved":
            missed.append(row["seed"])
        if ok and row["status"] == "solved" and row["objective"] > ip["objective"] * (1 + 1e-6):
            worse.append(row["seed"])
        print(
            f"| {row['seed']} | {len(spheres)} | {row['status']} | {row['objective']:.6f} | "
            f"{row['solve_s']:.3f} | {ip['status']} | {ip['objective']:.6f} | {ip['iterations']} | "
            f"{ip['time_s']:.3f} | {ratio:.2f} |"
        )
    print(
        f"\n{len(ratios)} problems; kestrel failed where IPOPT succeeded: {missed}; "
        f"kestrel worse by more than 1e-6 relative: {worse}; time ratio kestrel/IPOPT "
        f"median {statistics.median(ratios):.2f}, min {min(ratios):.2f}, max {max(ratios):.2f}"
    )


if __name__ == "__main__":
    main()
