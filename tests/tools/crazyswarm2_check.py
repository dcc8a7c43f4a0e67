#!/usr/bin/env python3
"""Development check of `kestrel export --format crazyswarm2`, independent of kestrel's own code:
loads every CSV the way Crazyswarm2's `uav_trajectory.py` does (numpy, 33 columns after a header,
Horner's rule) and compares it with the run — its report, and the trajectory each agent tracked
and the poses it flew as the ROS 2 bag of the same run holds them (read by the MCAP project's
`mcap-ros2-support`).

    pip install numpy==2.4.6 mcap==1.2.2 mcap-ros2-support==0.5.5
    kestrel run missions/two_rooms.toml --out runs/two_rooms -q
    kestrel export runs/two_rooms --format crazyswarm2 -o crazyswarm2
    kestrel export runs/two_rooms --format ros2-bag -o two_rooms.mcap
    python3 tests/tools/crazyswarm2_check.py runs/two_rooms crazyswarm2 two_rooms.mcap

Prints per agent the pieces, the largest distance from the tracked trajectory and from the flown
poses, and exits 1 on the first disagreement.
"""
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def load(path):
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=range(33), ndmin=2)
    return data


def position(data, t):
    start = 0.0
    for k, row in enumerate(data):
        if t <= start + row[0] or k + 1 == len(data):
            s = min(max(t - start, 0.0), row[0])
            # np.polyval wants the highest power first; the CSV is ascending.
            return np.array([np.polyval(row[1 + 8 * a: 9 + 8 * a][::-1], s) for a in range(3)])
        start += row[0]


def main(run_dir, out, bag):
    report = json.load(open(Path(run_dir) / "report.json"))
    plans, poses = {}, defaultdict(list)
    with open(bag, "rb") as f:
        for _, channel, _, ros in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            agent = channel.topic.split("/")[1]
            if channel.topic.endswith("/plan"):
                plans[agent] = [
                    (p.header.stamp.sec + p.header.stamp.nanosec * 1e-9,
                     np.array([p.pose.position.x, p.pose.position.y, p.pose.position.z]))
                    for p in ros.poses
                ]
            elif channel.topic.endswith("/pose"):
                poses[agent].append((
                    ros.header.stamp.sec + ros.header.stamp.nanosec * 1e-9,
                    np.array([ros.pose.position.x, ros.pose.position.y, ros.pose.position.z]),
                ))
    worst = 0.0
    for row in report["agents"]:
        name = row["name"]
        data = load(Path(out) / f"{name}.csv")
        duration = data[:, 0].sum()
        assert abs(duration - report["sim_time_s"]) < 0.05, (name, duration)
        off_plan = max(np.linalg.norm(position(data, t) - p) for t, p in plans[name])
        off_flown = max(np.linalg.norm(position(data, t) - p) for t, p in poses[name][::5])
        assert off_plan <= 0.0201, f"{name}: {off_plan:.4f} m off the tracked trajectory"
        parts = sorted(Path(out).glob(f"{name}.part*.csv"))
        if parts:
            joined = np.vstack([load(p) for p in parts])
            assert np.array_equal(joined, data), f"{name}: the parts are not the whole"
            assert all(len(load(p)) <= 15 for p in parts)
        else:
            assert len(data) <= 31
        worst = max(worst, off_plan)
        print(f"{name}: {len(data)} pieces in {max(1, len(parts))} upload(s), {duration:.1f} s, "
              f"{100 * off_plan:.2f} cm off the tracked trajectory, {100 * off_flown:.2f} cm off the flown poses")
    print(f"every CSV within {100 * worst:.2f} cm of its agent's tracked trajectory")


if __name__ == "__main__":
    main(*sys.argv[1:4])
