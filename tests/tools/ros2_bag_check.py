#!/usr/bin/env python3
"""Development check of `kestrel export --format ros2-bag`: decodes the bag with the MCAP project's
own readers (`mcap`, `mcap-ros2-support`, which parse the `ros2msg` schemas and CDR themselves) and
compares it with the run's report.

    pip install mcap==1.2.2 mcap-ros2-support==0.5.5
    kestrel run missions/two_rooms.toml --out runs/two_rooms -q
    kestrel export runs/two_rooms --format ros2-bag -o two_rooms.mcap
    python3 tests/tools/ros2_bag_check.py runs/two_rooms two_rooms.mcap

Prints per topic the messages and the schema, and exits 1 on the first disagreement.
"""
import json
import math
import sys
from collections import Counter, defaultdict

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def main(run_dir, bag):
    report = json.load(open(f"{run_dir}/report.json"))
    agents = [a["name"] for a in report["agents"]]
    counts, schemas = Counter(), {}
    poses = defaultdict(list)
    plans, tf, texts = {}, defaultdict(int), []
    with open(bag, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, ros in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            schemas[channel.topic] = schema.name
            t = message.log_time * 1e-9
            if channel.topic.endswith("/pose"):
                stamp = ros.header.stamp.sec + ros.header.stamp.nanosec * 1e-9
                assert abs(stamp - t) < 1e-6, (channel.topic, stamp, t)
                assert ros.header.frame_id == "world"
                q = ros.pose.orientation
                assert abs(q.x**2 + q.y**2 + q.z**2 + q.w**2 - 1) < 1e-5
                poses[channel.topic.split("/")[1]].append((t, ros.pose.position))
            elif channel.topic.endswith("/plan"):
                plans[channel.topic.split("/")[1]] = ros.poses
            elif channel.topic == "/tf":
                for tr in ros.transforms:
                    tf[tr.child_frame_id] += 1
            elif channel.topic == "/kestrel/report":
                texts.append(ros.data)
    for topic in sorted(counts):
        print(f"{topic:<28} {counts[topic]:>7}  {schemas[topic]}")
    assert len(texts) == 1 and json.loads(texts[0]) == report, "the report differs"
    sim_time = report["sim_time_s"]
    for a in agents:
        p = poses[a]
        assert p, f"no poses of {a}"
        assert all(x[0] <= y[0] for x, y in zip(p, p[1:])), f"{a}: poses out of order"
        assert abs(p[-1][0] - sim_time) < 0.05, f"{a}: poses end at {p[-1][0]}, the run at {sim_time}"
        flown = sum(math.dist((u.x, u.y, u.z), (v.x, v.y, v.z)) for (_, u), (_, v) in zip(p, p[1:]))
        row = next(r for r in report["agents"] if r["name"] == a)
        # The report's distance is the same flight, summed per tick.
        assert abs(flown - row["distance_m"]) < 0.02 * row["distance_m"] + 0.05, (a, flown, row["distance_m"])
        assert tf[a] == len(p), f"{a}: {tf[a]} transforms for {len(p)} poses"
        assert len(plans[a]) >= 2, f"{a}: a plan of {len(plans[a])} poses"
        print(f"{a}: {len(p)} poses over {p[-1][0]:.1f} s, {flown:.2f} m flown (report {row['distance_m']:.2f} m), plan of {len(plans[a])} poses")
    print("the bag agrees with the run")


if __name__ == "__main__":
    main(*sys.argv[1:3])
