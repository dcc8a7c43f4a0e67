#!/usr/bin/env python3
"""Development check of the mission schema with taplo, the TOML toolkit editors use (VS Code's Even
Better TOML, Helix): every shipped mission validates against `schema/mission.schema.json` through its
`#:schema` line, and every broken mission of `tests/data/invalid/` whose problem is one of shape — an
unknown key, a value of the wrong type or length, bad TOML, an unknown choice — is rejected.

    pip install taplo==0.9.3
    python3 tests/tools/schema_check.py

Problems that need the whole file (names, geometry, tasks) are `kestrel check`'s; the script prints
which of those the schema catches as well. Exits 1 on the first disagreement.
"""
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SCHEMA = (REPO / "schema" / "mission.schema.json").as_uri()
# The problems a schema sees in a file alone: these must be rejected.
SHAPE_CODES = {
    "mission::unknown_field",
    "mission::invalid_type",
    "mission::syntax",
    "mission::schema_version",
}


def taplo(*args):
    exe = shutil.which("taplo") or str(Path(sys.executable).parent / "taplo")
    out = subprocess.run(
        [exe, "lint", "--colors", "never", "--no-auto-config", *args],
        capture_output=True,
        text=True,
    )
    errors = [l for l in out.stderr.splitlines() if l.startswith("error:")]
    return out.returncode == 0, errors


def main():
    missions = sorted((REPO / "missions").glob("*.toml"))
    for m in missions:
        ok, errors = taplo(str(m))
        assert ok, f"{m.name}: {errors[:3]}"
    print(f"{len(missions)} shipped missions valid against the schema")

    expected = {}
    for line in (REPO / "tests/data/invalid/expected.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, code, _ = line.split()[:3]
            expected.setdefault(name, code)
    caught, must = [], 0
    for path in sorted((REPO / "tests/data/invalid").glob("*.toml")):
        ok, errors = taplo("--schema", SCHEMA, str(path))
        code = expected[path.name]
        if code in SHAPE_CODES or path.name.startswith("many_"):
            must += 1
            assert not ok, f"{path.name} ({code}) passes the schema"
        elif not ok:
            caught.append(f"{path.name} ({code}): {errors[0][7:] if errors else '?'}")
    print(f"{must} broken missions of shape rejected by the schema, as they must be")
    print(f"{len(caught)} more the schema catches before `kestrel check`:")
    for c in caught:
        print("  " + c)


if __name__ == "__main__":
    main()
