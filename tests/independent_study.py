"""The independent-simulator table of docs/diagnosis.md: diagnose records of
``independent_rig`` and print one markdown row per case.

    python tests/independent_study.py [--seeds 0,1,2] [--cases none,coulomb_friction,...]
        [--long] [--json OUT.json]

Cases are those of ``test_diagnose_independent`` (each hidden effect on its
excitation with its candidates; "none" = clean, every candidate, on both
excitations); ``--long`` uses 4 s at 1 kHz multisine records instead."""

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import numpy as np  # noqa: E402

import independent_rig as ir  # noqa: E402
from test_diagnose_independent import (  # noqa: E402
    ALL, CASES, LONG, MULTISINE, RESONANCE, diagnose_independent, named)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", default="0,1,2")
    p.add_argument("--cases", default=None)
    p.add_argument("--long", action="store_true")
    p.add_argument("--json", type=Path, default=None)
    a = p.parse_args(argv)
    seeds = tuple(int(s) for s in a.seeds.split(","))
    cases = [("none", MULTISINE, ALL), ("none", RESONANCE, ALL)] + CASES
    if a.long:
        cases = [(n, LONG, c) for n, e, c in cases if e is MULTISINE]
    if a.cases:
        keep = a.cases.split(",")
        cases = [c for c in cases if c[0] in keep]
    rows = []
    print("| hidden effect | excitation | named (of n) | other answers | gap before (median) "
          "| gap after (median / max) | s per diagnosis |")
    print("|---|---|---|---|---|---|---|")
    for name, exc, cands in cases:
        hidden = {} if name == "none" else {name: ir.NOMINAL[name]}
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            reps = diagnose_independent(Path(tmp), hidden, exc, cands, seeds)
            wall = (time.perf_counter() - t0) / len(seeds)
        ok = [r["effect"] == "none" and r["effects"] == [] if name == "none" else named(r, name)
              for r in reps]
        other = {}
        for r, good in zip(reps, ok):
            if not good:
                key = r["effect"] if r["effects"] in ([], [r["effect"]]) else "+".join(
                    r["effects"])
                other[key] = other.get(key, 0) + 1
        before = [r["gap_before"] for r in reps]
        after = [r["gap_after"] for r in reps]
        exc_name = f"{exc[0]} {exc[1]:g} s at {exc[2]:g} Hz"
        print(f"| {name} | {exc_name} | **{sum(ok)}**/{len(reps)} | "
              f"{', '.join(f'{k} {v}' for k, v in other.items()) or '—'} | "
              f"{np.median(before):.3g} | {np.median(after):.3g} / {max(after):.3g} | "
              f"{wall:.0f} |", flush=True)
        rows.append({"effect": name, "excitation": list(exc), "seeds": list(seeds),
                     "answers": [r["effect"] for r in reps], "effects": [r["effects"] for r in reps],
                     "gap_before": before, "gap_after": after, "named": ok,
                     "seconds_per_diagnosis": wall})
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
