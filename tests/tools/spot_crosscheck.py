#!/usr/bin/env python3
"""Development cross-check of `kestrel ltl` against Spot (not run by CI; needs `pip install spottl`).

For random formulas from Spot's randltl, and for the Dwyer patterns, it reads kestrel's HOA output with
Spot's HOA parser (interoperability) and checks language equivalence with Spot's own automaton.

    python3 tests/tools/spot_crosscheck.py [KESTREL_BINARY] [COUNT]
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
print(f"{len(formulas)} formulas: all equivalent to Spot's automata; states: kestrel {ours_total}, Spot {spot_total}")
