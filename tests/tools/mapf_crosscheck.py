#!/usr/bin/env python3
"""Development cross-check of kestrel's coordination against grid MAPF solvers (not run by CI; needs
`pip install pymapf==0.9.0`).

Solves the first N agents of a MovingAI scenario on its grid map with pymapf's PIBT, LaCAM and
prioritized planning (4-connected, unit moves, agents parked at their goals: the solvers' own
problem) and puts them beside what `kestrel bench coordination --movingai` measured on the same
instances. The lower bound is the sum over agents of their 4-connected shortest path lengths (BFS,
computed here: the scenario's own column is the 8-connected octile length on some maps); kestrel's figure is its flowtime ratio
(the sum of flight times over the sum of solo flight times, its own lower bound in continuous time).

    python3 tests/tools/mapf_crosscheck.py MAP SCEN [--agents 8,16,32,64] [--kestrel BINARY | --json FILE]
        [--time-limit S]

With `--kestrel` the bench is run (release binary; minutes at 64 agents); with `--json` a saved
`kestrel bench coordination --movingai … --json` output is read; with neither only the solvers run.
"""
import argparse
import collections
import json
import subprocess
import sys
import time

import pymapf


def read_map(path):
    """The MovingAI grid: rows of booleans, True where blocked (src/movingai.rs reads the same)."""
    with open(path) as f:
        lines = f.read().splitlines()
    height = width = None
    at = 0
    while at < len(lines) and lines[at].strip() != "map":
        key, _, value = lines[at].partition(" ")
        if key == "height":
            height = int(value)
        elif key == "width":
            width = int(value)
        at += 1
    rows = lines[at + 1 : at + 1 + height]
    if height is None or width is None or len(rows) != height:
        sys.exit(f"{path}: not a MovingAI map (height, width, map, then {height} rows)")
    blocked = {"@", "O", "T", "W"}
    return [[c in blocked for c in row[:width]] for row in rows]


def read_scenario(path, count):
    """The first `count` agents: ((row, col) start, (row, col) goal, optimal length)."""
    agents = []
    with open(path) as f:
        for line in f.read().splitlines()[1:]:
            fields = line.split()
            if len(fields) < 9:
                continue
            sx, sy, gx, gy = (int(v) for v in fields[4:8])
            agents.append(((sy, sx), (gy, gx), float(fields[8])))
            if len(agents) == count:
                break
    if len(agents) < count:
        sys.exit(f"{path}: only {len(agents)} agents, {count} asked for")
    return agents


def bfs_length(grid, start, goal):
    """4-connected shortest path length, by breadth-first search."""
    h, w = len(grid), len(grid[0])
    seen = {start: 0}
    queue = collections.deque([start])
    while queue:
        cell = queue.popleft()
        if cell == goal:
            return seen[cell]
        r, c = cell
        for n in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if 0 <= n[0] < h and 0 <= n[1] < w and not grid[n[0]][n[1]] and n not in seen:
                seen[n] = seen[cell] + 1
                queue.append(n)
    return None


def solve(grid, agents, solver, time_limit):
    problem = pymapf.MAPFProblem(
        pymapf.GridMap([[1 if b else 0 for b in row] for row in grid]),
        [pymapf.Agent(f"a{i}", s, g) for i, (s, g, _) in enumerate(agents)],
    )
    kwargs = {"time_limit": time_limit} if solver in ("pibt", "lacam") else {}
    started = time.perf_counter()
    try:
        solution = pymapf.solve(problem, solver, **kwargs)
    except Exception as e:  # a solver that gives up raises in some versions
        return None, time.perf_counter() - started, str(e)
    wall = time.perf_counter() - started
    if solution is None:
        return None, wall, "no solution"
    if not solution.is_valid():
        return None, wall, f"invalid: {solution.first_conflict()}"
    return solution, wall, ""


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("map")
    parser.add_argument("scen")
    parser.add_argument("--agents", default="8,16,32,64")
    parser.add_argument("--kestrel", help="the kestrel binary: run its bench on the instances")
    parser.add_argument("--json", help="a saved `kestrel bench coordination --movingai` output")
    parser.add_argument("--time-limit", type=float, default=60.0, help="per solve, s")
    args = parser.parse_args()
    sizes = [int(n) for n in args.agents.split(",")]
    grid = read_map(args.map)

    kestrel = {}
    if args.kestrel or args.json:
        if args.kestrel:
            out = subprocess.run(
                [args.kestrel, "bench", "coordination", "--movingai", args.map, "--scen",
                 args.scen, "--agents", args.agents, "--json"],
                check=True, capture_output=True, text=True,
            ).stdout
        else:
            with open(args.json) as f:
                out = f.read()
        runs = json.loads(out)
        for run in runs["runs"] if isinstance(runs, dict) else runs:
            kestrel[run["agents"]] = run

    print(f"{'agents':>6} {'solver':>12} {'success':>9} {'SOC/LB':>8} {'makespan':>9} {'wall s':>8}")
    for n in sizes:
        agents = read_scenario(args.scen, n)
        lengths = [bfs_length(grid, s, g) for s, g, _ in agents]
        if any(length is None for length in lengths):
            sys.exit(f"{args.scen}: an agent of the first {n} cannot reach its goal on the grid")
        bound = sum(lengths)
        for solver in ("pibt", "lacam", "prioritized"):
            solution, wall, why = solve(grid, agents, solver, args.time_limit)
            if solution is None:
                print(f"{n:>6} {solver:>12} {'0/' + str(n):>9} {'-':>8} {'-':>9} {wall:>8.2f}  {why}")
                continue
            ratio = solution.sum_of_costs / bound if bound else float("nan")
            print(f"{n:>6} {solver:>12} {f'{n}/{n}':>9} {ratio:>8.3f} {solution.makespan:>9} {wall:>8.2f}")
        if n in kestrel:
            k = kestrel[n]
            print(
                f"{n:>6} {'kestrel':>12} {str(k['satisfied']) + '/' + str(n):>9} "
                f"{k['flowtime_ratio']:>8.3f} {k['makespan_s']:>8.1f}s {k['wall_s']:>8.2f}"
                f"  (flight time over solo flight time; {k['speed_vs_real_time']:.1f}× real time)"
            )


if __name__ == "__main__":
    main()
