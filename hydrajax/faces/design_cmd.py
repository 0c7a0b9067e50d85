"""``hydrajax design --rig RIG.toml --effects a,b,c --duration T --rate R --out DIR``: plan the test before it runs.

Designs the valve command (a multisine: fixed log-spaced lines, optimised
amplitudes and phases) that maximises the D-optimal criterion — log det of the
candidate effects' Fisher information after the rig's calibration and initial
state are profiled out — for the candidate effects at their assumed strengths,
within the spool, command-rate, stroke and pressure limits, and compares it
with the built-in multisine and resonance excitations of the same length and
rate. Writes ``DIR/command.csv`` (columns t and xv, or t and i with
``--command i``, in SI: play it, record xp, P1, P2 beside it and give the file
to ``hydrajax diagnose``),
``DIR/design.json`` and ``DIR/design.png``. See docs/design.md. Exit codes: 0
done, 2 invalid input.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np

from ..io.errors import DataError
from ..io.json_files import write_json
from ..io.schema import ConfigError
from ..units import QuantityError, to_si
from ..workflows.design import Limits, design_excitation
from ..workflows.design.rig_design import MAX_STEPS
from ..workflows.diagnosis.effects import SYSTEM_EFFECTS
from ..workflows.diagnosis.generator import hydraulic_frequency
from ..workflows.diagnosis.records import COMMAND_COLUMNS
from .config.rig import read_rig_source
from .figures.design import design_figure


def register(subparsers) -> None:
    doc = __doc__.split("\n\n")
    p = subparsers.add_parser("design", help="design the excitation of a diagnosis test",
                              description=doc[1])
    p.add_argument("--rig", type=Path, required=True, help="rig TOML or valve–cylinder circuit file (as for hydrajax diagnose)")
    p.add_argument("--effects", required=True, metavar="NAMES",
                   help=f"comma-separated candidate effects, some of {', '.join(SYSTEM_EFFECTS)}")
    p.add_argument("--duration", required=True, metavar="T",
                   help="record length, with units or in s (e.g. '0.8 s')")
    p.add_argument("--rate", required=True, metavar="R",
                   help="sampling rate, with units or in Hz (e.g. '400 Hz')")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="output folder (command.csv, design.json, design.png)")
    p.add_argument("--strengths", default=None, metavar="EFFECT.PARAM=VALUE,...",
                   help="assumed strengths in SI (e.g. 'cylinder_leakage.R_ip=2e-12'); "
                        "default each parameter's typical scale")
    p.add_argument("--command", choices=COMMAND_COLUMNS, default="xv",
                   help="what the rig plays: the spool position xv [m] (default) or the valve "
                        "current i [A], scaled by the rig's valve.rated_current")
    p.add_argument("--lines", type=int, default=8, metavar="N",
                   help="lines of the multisine (default 8)")
    p.add_argument("--f-min", default=None, metavar="F",
                   help="lowest line, with units or in Hz (default 1/duration)")
    p.add_argument("--f-max", default=None, metavar="F",
                   help="highest line, with units or in Hz (default 1.25 f_h, at most rate/4)")
    p.add_argument("--spool-limit", default=None, metavar="X",
                   help="bound on |xv|, with units or in m (default the rig's L)")
    p.add_argument("--rate-limit", default=None, metavar="V",
                   help="bound on |dxv/dt|, with units or in m/s (default L 2π f_max)")
    p.add_argument("--stroke-margin", type=float, default=0.1, metavar="FRACTION",
                   help="share of the stroke kept free at each end (default 0.1)")
    p.add_argument("--pressure-margin", type=float, default=0.05, metavar="FRACTION",
                   help="share of P_S - P_R kept from P_R and from P_S (default 0.05)")
    p.add_argument("--max-steps", type=int, default=MAX_STEPS, metavar="N",
                   help=f"optimiser steps, accepted or not (default {MAX_STEPS})")
    p.add_argument("--no-figures", action="store_true", help="skip design.png")
    p.set_defaults(func=run_design)


def _quantity(option, value, unit):
    try:
        x = float(value)  # a bare number is SI
    except ValueError:
        x = None
    try:
        x = to_si(value, unit) if x is None else x
    except QuantityError as e:
        raise QuantityError(f"{option} {value!r}: {e}") from None
    if not (np.isfinite(x) and x > 0):
        raise QuantityError(f"{option} {value!r}: expected a quantity > 0 (in {unit})")
    return x


def parse_effects(text: str) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ConfigError(f"--effects {text!r}: expected comma-separated names, some of "
                          f"{list(SYSTEM_EFFECTS)}")
    for n in names:
        if n not in SYSTEM_EFFECTS:
            raise ConfigError(f"--effects: unknown effect {n!r}; expected some of "
                              f"{list(SYSTEM_EFFECTS)}")
    return names


def parse_strengths(text: str | None, effects) -> dict:
    if not text:
        return {}
    out = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        key, sep, value = item.partition("=")
        effect, dot, param = key.strip().partition(".")
        if not sep or not dot:
            raise ConfigError(f"--strengths {item!r}: expected EFFECT.PARAMETER=VALUE "
                              "(e.g. cylinder_leakage.R_ip=2e-12)")
        if effect not in effects:
            raise ConfigError(f"--strengths {item!r}: effect {effect!r} is not among --effects "
                              f"{list(effects)}")
        try:
            v = float(value)
        except ValueError:
            raise ConfigError(f"--strengths {item!r}: value {value.strip()!r} is not a number "
                              "(SI units)") from None
        out.setdefault(effect, {})[param] = v
    return out


def run_design(args) -> int:
    try:
        effects = parse_effects(args.effects)
        if not args.rig.exists():
            raise DataError(f"{args.rig}: no such file")
        rig_file = read_rig_source(args.rig)[0]
        rig = rig_file.rig()
        duration = _quantity("--duration", args.duration, "s")
        rate = _quantity("--rate", args.rate, "Hz")
        f_min = None if args.f_min is None else _quantity("--f-min", args.f_min, "Hz")
        f_max = None if args.f_max is None else _quantity("--f-max", args.f_max, "Hz")
        for option, v in (("--stroke-margin", args.stroke_margin),
                          ("--pressure-margin", args.pressure_margin)):
            if not 0 <= v < 0.5:
                raise ConfigError(f"{option} {v:g}: expected a fraction in [0, 0.5)")
        limits = Limits(
            spool=None if args.spool_limit is None else _quantity("--spool-limit",
                                                                   args.spool_limit, "m"),
            command_rate=None if args.rate_limit is None else _quantity("--rate-limit",
                                                                        args.rate_limit, "m/s"),
            stroke_margin=args.stroke_margin, pressure_margin=args.pressure_margin)
        if args.lines < 1:
            raise ConfigError(f"--lines {args.lines}: expected an integer >= 1")
        if args.max_steps < 1:
            raise ConfigError(f"--max-steps {args.max_steps}: expected an integer >= 1")
        strengths = parse_strengths(args.strengths, effects)
        design = design_excitation(rig, effects, duration, rate, strengths=strengths,
                                   limits=limits, n_frequencies=args.lines, f_min=f_min,
                                   f_max=f_max, max_steps=args.max_steps,
                                   sigma=rig_file.noise.sigma(), command=args.command,
                                   log=print)
    except ValueError as e:  # ConfigError, DataError, QuantityError, ParameterError
        print(f"hydrajax design: {e}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t, u = design.command_samples()
    with open(out / "command.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(("t", design.command_column))
        for row in zip(t, u):
            w.writerow([repr(float(v)) for v in row])
    write_json(out / "design.json", design.report() | {"rig": str(args.rig),
                                                       "f_h_Hz": hydraulic_frequency(rig)})
    if not args.no_figures:
        design_figure(out, design)
    _print(design, out, args.no_figures)
    return 0


def _print(design, out, no_figures):
    a = design.assessments
    print(f"criterion (log det S / n_e): start {design.criterion_start:.4g}, designed "
          f"{design.criterion:.4g}; multisine {a['multisine'].criterion:.4g}, resonance "
          f"{a['resonance'].criterion:.4g}")
    print(f"optimiser: {design.optimiser['result']}, {design.optimiser['steps']} steps"
          + (f"; amplitudes scaled by {design.amplitude_factor:.3g} to meet the limits"
             if design.amplitude_factor != 1 else ""))
    print("signal-to-noise (strength / standard error, all candidates and the calibration "
          "estimated together):")
    names = list(a["designed"].snr)
    print(f"  {'parameter':32s} {'designed':>10s} {'multisine':>10s} {'resonance':>10s}")
    for n in names:
        print(f"  {n:32s} " + " ".join(f"{a[k].snr[n]:10.3g}"
                                      for k in ("designed", "multisine", "resonance")))
    print("limits of the designed record (bound, predicted extreme, margin):")
    for k, v in a["designed"].limits.items():
        print(f"  {k:14s} {v['bound']:10.4g} {v['extreme']:10.4g} {v['margin']:10.4g} "
              f"{v['unit']}{'' if v['ok'] else '  VIOLATED'}")
    if design.command_column == "i":
        print(f"command.csv holds the valve current i = x_v / {design.command_gain:.4g} m/A "
              "(L over the rig's rated current)")
    print(f"wrote {out / 'command.csv'}, {out / 'design.json'}"
          + ("" if no_figures else f", {out / 'design.png'}"))
