#!/usr/bin/env python3
"""Development check of a run's `metrics.csv` with polars: one row per agent per tick, and per agent
the minimum separation and clearance equal to `report.json`'s.

    pip install polars==1.37.1
    kestrel run missions/contention_swap_gap.toml --out runs/swap -q
    python3 tests/tools/metrics_check.py runs/swap

Prints per agent its rows and minima beside the report's; exits 1 on the first disagreement.
"""
import json
import sys
from pathlib import Path

import polars as pl


def main(run_dir):
    report = json.load(open(Path(run_dir) / "report.json"))
    table = pl.read_csv(Path(run_dir) / "metrics.csv")
    per_agent = table.group_by("agent").agg(
        pl.len().alias("rows"),
        pl.col("separation_m").min().alias("separation"),
        pl.col("clearance_m").min().alias("clearance"),
        pl.col("speed_m_s").max().alias("top_speed"),
    )
    by_name = {r["agent"]: r for r in per_agent.iter_rows(named=True)}
    for a in report["agents"]:
        row = by_name[a["name"]]
        assert row["rows"] == report["ticks"], (a["name"], row["rows"], report["ticks"])
        assert row["separation"] == a["min_separation_m"], (a["name"], row["separation"], a["min_separation_m"])
        assert row["clearance"] == a["min_clearance_m"], (a["name"], row["clearance"], a["min_clearance_m"])
        print(f"{a['name']}: {row['rows']} rows, separation ≥ {row['separation']:.4f} m, clearance ≥ "
              f"{row['clearance']:.4f} m (report: {a['min_separation_m']:.4f}, {a['min_clearance_m']:.4f}), "
              f"top speed {row['top_speed']:.2f} m/s")
    print("the table agrees with the report")


if __name__ == "__main__":
    main(sys.argv[1])
