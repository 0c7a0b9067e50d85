"""Detection power of `diagnose`: how often the hidden effect is named, per effect and strength.

    python benchmarks/detection_power.py --seeds 10 --out results/detection_power

For every effect of the system library (and "none"), data are generated with
the effect hidden at a few strengths (fractions of the nominal strength below)
plus noise σ_x = 1 µm, σ_P = 20 kPa, under a multi-sine excitation (0.8 s at
250 Hz), and diagnosed with the whole library as candidates. Records, per
effect and strength: the share of seeds in which the effect is named first,
answered "cannot tell" or "none", and the median gap_after (1 = noise floor).
Writes ``detection_power.json`` and ``detection_power.png`` (power vs strength).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from hydrajax.workflows.diagnosis import Rig, diagnose_time_series, generate

RIG = Rig(PS=1e7, PR=0.0, alpha=2e-5, L=1e-3, A1=5e-4, A2=5e-4, V10=7e-5, V20=7e-5,
          stroke=0.2, beta=1e9, m=20.0, b=2000.0)

#: Nominal (realistic) strengths on this rig.
NOMINAL = {
    "valve_leakage": {"x0": 2e-5, "k": 0.3},      # x0 = 2 % of L
    "valve_lap": {"lap": -3e-5},                   # 3 % of L overlap (deadzone)
    "cylinder_leakage": {"R_ip": 2e-12},           # 10 mL/min per bar
    "coulomb_friction": {"mu": 200.0},             # 4 % of the stall force
    "spool_dynamics": {"tau": 5e-3},               # 32 Hz spool bandwidth
    "entrained_air": {"X_air": 2e-3},              # beta_eff = 0.71 beta at 5 MPa
}
SHAPE_PARAMETERS = {"k"}


def scaled(name, fraction):
    return {k: (v if k in SHAPE_PARAMETERS else v * fraction) for k, v in NOMINAL[name].items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[1])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--fractions", default="0.1,0.3,1.0")
    ap.add_argument("--effects", default=",".join(["none"] + list(NOMINAL)))
    ap.add_argument("--out", type=Path, default=Path("results/detection_power"))
    args = ap.parse_args(argv)
    fractions = [float(f) for f in args.fractions.split(",")]
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in args.effects.split(","):
        for frac in ([1.0] if name == "none" else fractions):
            answers, gaps = [], []
            t0 = time.time()
            for seed in range(args.seeds):
                hidden = {} if name == "none" else {name: scaled(name, frac)}
                data = generate(RIG, "multisine", hidden, seed=seed, duration=0.8, rate=250.0)
                rep = diagnose_time_series(data, RIG)
                answers.append(rep["effect"])
                gaps.append(rep["gap_after"])
            row = {"effect": name, "fraction": frac,
                   "strength": {} if name == "none" else scaled(name, frac),
                   "named": float(np.mean([a == name for a in answers])),
                   "cannot_tell": float(np.mean([a == "cannot tell" for a in answers])),
                   "none": float(np.mean([a == "none" for a in answers])),
                   "answers": answers, "median_gap_after": float(np.median(gaps)),
                   "seconds": time.time() - t0}
            print(json.dumps({k: v for k, v in row.items() if k != "answers"}), flush=True)
            rows.append(row)
            (args.out / "detection_power.json").write_text(json.dumps(rows, indent=2))
    _figure(rows, args.out / "detection_power.png")


def _figure(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for name in dict.fromkeys(r["effect"] for r in rows):
        rs = [r for r in rows if r["effect"] == name]
        ax.plot([r["fraction"] for r in rs], [r["named"] for r in rs], "o-", label=name)
    ax.set_xscale("log")
    ax.set_xlabel("strength / nominal strength")
    ax.set_ylabel("share of seeds named correctly")
    ax.axhline(0.9, color="0.7", ls="--")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
