"""Detection power of `diagnose`: how often the hidden effect is named, per effect and strength.

    python benchmarks/detection_power.py --seeds 10 --out results/detection_power

For every effect of the system library (and "none"), one record is simulated
with the effect hidden at a few strengths (fractions of the nominal strength
below) and diagnosed under ``--seeds`` independent noise realisations
(σ_x = 1 µm, σ_P = 20 kPa; the excitation is the same in every seed, so the
rig is simulated once per strength and every diagnosis reuses one compiled
program). Excitation per effect (``EXCITATION``): the multi-sine (0.8 s at
250 Hz) for the motion effects, the ``resonance`` multi-sine (0.5 s at 800 Hz,
lines at 0.65 and 0.87 of the hydraulic frequency) for entrained air and spool
lag, which the slow multi-sine barely excites, and for the cross-port leak,
which the slow one cannot tell from a spool lag. ``--excitation designed``: the
command ``hydrajax design`` plans for the hidden effect alone at its nominal
strength (``design_excitation``, D-optimal, default limits), with the duration
and rate of that effect's built-in excitation, so that the rows compare
excitations at equal length, rate and limits. Candidates: the whole system
library unless ``--candidates`` names fewer.

Records, per effect and strength: the share of seeds in which the effect is
named first (and the alternatives within ΔBIC 10 of the named one), answered
"cannot tell", "none" or something else, the median and
largest gap_after (held-out rms residual over the noise, 1 = noise floor), the
fitted strengths, the seconds per diagnosis (the first one includes compiling)
and the largest integration error of the fixed-step fits (in σ). Writes
``detection_power.json`` and ``detection_power.png`` (power vs strength) under
``--out`` (``results/`` is not tracked), and prints one JSON line per row.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from hydrajax.io.json_files import dumps, write_json
from hydrajax.workflows.diagnosis import Rig, diagnose_time_series
from hydrajax.workflows.diagnosis.effects import SYSTEM_EFFECTS
from hydrajax.workflows.diagnosis.generator import generate_seeds

RIG = Rig(PS=1e7, PR=0.0, alpha=2e-5, L=1e-3, A1=5e-4, A2=5e-4, V10=7e-5, V20=7e-5,
          stroke=0.2, beta=1e9, m=20.0, b=2000.0)

#: Nominal (realistic) strengths on this rig.
NOMINAL = {
    "valve_leakage": {"x0": 2e-5, "k": 0.3},      # x0 = 2 % of L
    "valve_lap": {"lap": -3e-5},                   # 3 % of L overlap (deadzone)
    "cylinder_leakage": {"R_ip": 2e-12},           # 0.12 L/min per MPa
    "coulomb_friction": {"mu": 200.0},             # 4 % of the stall force
    "spool_dynamics": {"tau": 5e-3},               # 32 Hz spool bandwidth
    "entrained_air": {"X_air": 2e-3},              # beta_eff = 0.71 beta at 5 MPa
}
SHAPE_PARAMETERS = {"k"}
#: (excitation, duration [s], sampling rate [Hz]) per hidden effect.
MULTISINE = ("multisine", 0.8, 250.0)
RESONANCE = ("resonance", 0.5, 800.0)
#: The slow multi-sine cannot tell a cross-port leak from a 0.16 ms spool lag on this
#: load (docs/diagnosis.md); the resonance lines, where compliance matters, can.
EXCITATION = {"none": MULTISINE, "valve_leakage": MULTISINE, "valve_lap": MULTISINE,
              "cylinder_leakage": RESONANCE, "coulomb_friction": MULTISINE,
              "spool_dynamics": RESONANCE, "entrained_air": RESONANCE}


def scaled(name, fraction):
    return {k: (v if k in SHAPE_PARAMETERS else v * fraction) for k, v in NOMINAL[name].items()}


_DESIGNS = {}


def designed_command(name, duration, rate, log=None):
    """The designed excitation for ``name`` alone at its nominal strength (cached)."""
    key = (name, duration, rate)
    if key not in _DESIGNS:
        from hydrajax.workflows.design import design_excitation

        t0 = time.time()
        d = design_excitation(RIG, [name], duration, rate,
                              strengths={name: NOMINAL[name]})
        if not d.assessments["designed"].within_limits:
            raise RuntimeError(f"the design for {name} breaks a limit")
        _DESIGNS[key] = d
        if log:
            log(f"  designed for {name} in {time.time() - t0:.0f} s: criterion "
                f"{d.criterion_start:.4g} -> {d.criterion:.4g}")
    return _DESIGNS[key]


def run_case(name, fraction, seeds, candidates=None, excitation=None, log=None):
    """Diagnose ``len(seeds)`` noise realisations of one hidden-effect record; one row."""
    kind, duration, rate = excitation or EXCITATION[name]
    hidden = {} if name == "none" else {name: scaled(name, fraction)}
    if kind == "designed":
        _, duration, rate = EXCITATION[name]
        command = designed_command(name, duration, rate, log).signal
    else:
        command = kind
    records = generate_seeds(RIG, command, hidden, seeds, duration=duration, rate=rate)
    answers, alternatives, effects, gaps_b, gaps_a, fitted, secs = [], [], [], [], [], [], []
    integration = []
    for data in records:
        t0 = time.time()
        rep = diagnose_time_series(data, RIG, effects=candidates)
        secs.append(time.time() - t0)
        answers.append(rep["effect"])
        alternatives.append(rep["alternatives"].get(rep["effect"], []))
        effects.append(rep["effects"])
        gaps_b.append(rep["gap_before"])
        gaps_a.append(rep["gap_after"])
        integration.append(max(v for e in rep["integration_error"].values() for v in e.values()))
        fitted.append({k: v["value"] for k, v in rep["parameters"].items()
                       if name != "none" and k.startswith(name + ".")})
        if log:
            log(f"  {name} x{fraction} seed {data.source.split()[-1]}: {rep['effect']} "
                f"{rep['effects']} gap {rep['gap_before']:.3g} -> {rep['gap_after']:.3g} "
                f"({secs[-1]:.0f} s)")
    return {"effect": name, "fraction": fraction,
            "strength": {} if name == "none" else scaled(name, fraction),
            "excitation": {"kind": kind, "duration_s": duration, "rate_Hz": rate},
            "noise": {"x_p_m": 1e-6, "P_Pa": 2e4},
            "candidates": candidates or list(SYSTEM_EFFECTS),
            "seeds": list(seeds),
            "named": float(np.mean([a == name for a in answers])),
            "cannot_tell": float(np.mean([a == "cannot tell" for a in answers])),
            "none": float(np.mean([a == "none" for a in answers])),
            "answers": answers, "alternatives": alternatives, "effects": effects,
            "gap_before": gaps_b, "gap_after": gaps_a,
            "median_gap_after": float(np.median(gaps_a)), "max_gap_after": float(np.max(gaps_a)),
            "fitted": fitted, "seconds_per_diagnosis": float(np.mean(secs)),
            "seconds_first_diagnosis": float(secs[0]),
            "max_integration_error_sigma": float(np.max(integration))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[1])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--fractions", default="0.1,0.3,1.0",
                    help="strengths as fractions of NOMINAL, comma-separated")
    ap.add_argument("--effects", default=",".join(["none"] + list(NOMINAL)))
    ap.add_argument("--candidates", default="",
                    help="candidate effects, comma-separated (default: the whole library)")
    ap.add_argument("--excitation", default="auto",
                    choices=["auto", "multisine", "resonance", "designed"],
                    help="auto: EXCITATION per effect; designed: planned for the effect "
                         "with the length and rate of its EXCITATION")
    ap.add_argument("--out", type=Path, default=Path("results/detection_power"))
    args = ap.parse_args(argv)
    exc = {"auto": None, "multisine": MULTISINE, "resonance": RESONANCE,
           "designed": ("designed", None, None)}[args.excitation]
    fractions = [float(f) for f in args.fractions.split(",")]
    candidates = [c for c in args.candidates.split(",") if c] or None
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "detection_power.json"
    rows = json.loads(path.read_text()) if path.exists() else []
    done = {(r["effect"], r["fraction"], len(r["seeds"]), r["excitation"]["kind"]) for r in rows}
    for name in args.effects.split(","):
        for frac in ([1.0] if name == "none" else fractions):
            kind = (exc or EXCITATION[name])[0]
            if (name, frac, args.seeds, kind) in done:
                continue
            row = run_case(name, frac, range(args.seeds), candidates, exc,
                           log=lambda s: print(s, flush=True))
            print(dumps({k: v for k, v in row.items()
                         if k not in ("answers", "alternatives", "effects", "gap_before",
                                      "gap_after", "fitted", "seeds", "candidates")}, indent=None),
                  flush=True)
            rows.append(row)
            write_json(path, rows, indent=2)
            _figure(rows, args.out / "detection_power.png")


def weakest_found(rows, name, share=0.9):
    """Smallest fraction of the nominal strength named in >= ``share`` of the seeds."""
    ok = [r["fraction"] for r in rows if r["effect"] == name and r["named"] >= share]
    return min(ok) if ok else None


def _figure(rows, path):
    # matplotlib only where a figure is drawn (not for --help)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    styles = [(m, ls) for ls in ("-", "--", ":") for m in "osD^v<>"]  # curves overlap
    for i, (name, kind) in enumerate(dict.fromkeys((r["effect"], r["excitation"]["kind"])
                                                   for r in rows)):
        rs = sorted((r for r in rows if r["effect"] == name and r["excitation"]["kind"] == kind),
                    key=lambda r: r["fraction"])
        marker, ls = styles[i % len(styles)]
        ax.plot([r["fraction"] for r in rs], [r["named"] for r in rs], marker=marker, ls=ls,
                mfc="none", label=f"{name}, {kind} ({len(rs[0]['seeds'])} seeds)")
    ax.set_xscale("log")
    ax.set_xlabel("strength / nominal strength")
    ax.set_ylabel("share of seeds named correctly")
    ax.set_ylim(-0.05, 1.05)
    ax.axhline(0.9, color="0.7", ls="--")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
