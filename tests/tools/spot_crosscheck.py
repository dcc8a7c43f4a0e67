#!/usr/bin/env python3
"""Development cross-check of `kestrel ltl` against Spot (not run by CI; needs `pip install spottl`).

For random formulas from Spot's randltl, and for the Dwyer patterns, it reads kestrel's HOA output with
Spot's HOA parser (interoperability) and checks language equivalence with Spot's own automaton.

    python3 tests/tools/spot_crosscheck.py [KESTREL_BINARY] [COUNT]

Then every formula of `kestrel bench ltl` (families, specs, its 200 seeded random formulas): equivalence,
states and time per family beside Spot's.
"""
import subprocess
import sys

import spot
import spot.gen as sg

binary = sys.argv[1] if len(sys.argv) > 1 else "target/release/kestrel"
count = int(sys.argv[2]) if len(sys.argv) > 2 else 500

formulas = [str(f) for f in spot.randltl(["a", "b", "c", "d"], count, seed=7, tree_size=15)]
formulas += [f.to_str() for f in sg.ltl_patterns(sg.LTL_DAC_PATTERNS)]
ours_total = spot_total = 0
for text in formulas:
    out = subprocess.run([binary, "ltl", text, "--hoa"], capture_output=True, text=True, check=True).stdout
    ours = spot.automaton(out)
    theirs = spot.translate(text, "Buchi", "state-based", "small", "high")
    if not spot.are_equivalent(ours, theirs):
        print(f"NOT EQUIVALENT: {text}")
        sys.exit(1)
    ours_total += ours.num_states()
    spot_total += theirs.num_states()
print(f"{len(formulas)} formulas: all equivalent to Spot's automata; states: kestrel {ours_total}, Spot {spot_total}", flush=True)

# Every formula of `kestrel bench ltl` (its families, the specs and its seeded random formulas), per
# family: equivalence, states and translation time (kestrel's median from the bench, Spot's best of three).
import json
import time
from collections import defaultdict

rows = json.loads(subprocess.run([binary, "bench", "ltl", "--json"], capture_output=True, text=True, check=True).stdout)
totals = defaultdict(lambda: [0, 0, 0, 0.0, 0.0, 0, 0, 0])
for r in rows:
    text = r["formula"]
    out = subprocess.run([binary, "ltl", text, "--hoa"], capture_output=True, text=True, check=True).stdout
    ours = spot.automaton(out)
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        theirs = spot.translate(text, "Buchi", "state-based", "small", "high")
        best = min(best, time.perf_counter() - t)
    # Equivalence of large nondeterministic automata needs a costly complement: checked up to 64 states.
    if max(ours.num_states(), theirs.num_states()) <= 64 and not spot.are_equivalent(ours, theirs):
        print(f"NOT EQUIVALENT: {text}")
        sys.exit(1)
    family = "specs" if r["family"].startswith("specs/") else r["family"]
    t = totals[family]
    t[0] += 1
    t[1] += ours.num_states()
    t[2] += theirs.num_states()
    t[3] += r["time_s"]
    t[4] += best
    t[5] += ours.num_states() < theirs.num_states()
    t[6] += ours.num_states() == theirs.num_states()
    t[7] += ours.num_states() > theirs.num_states()
print(f"{'family':<10} {'formulas':>8} {'kestrel':>8} {'Spot':>6} {'smaller':>8} {'equal':>6} {'larger':>7} {'kestrel ms':>11} {'Spot ms':>8}")
for family, t in totals.items():
    print(f"{family:<10} {t[0]:>8} {t[1]:>8} {t[2]:>6} {t[5]:>8} {t[6]:>6} {t[7]:>7} {t[3] * 1e3:>11.1f} {t[4] * 1e3:>8.1f}")
