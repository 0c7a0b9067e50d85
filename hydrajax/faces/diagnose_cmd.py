"""``hydrajax diagnose DATA.csv --rig RIG.toml --out DIR`` and ``hydrajax diagnose BENCH_FOLDER --out DIR``.

Calibrates the baseline, locates where the residuals concentrate, ranks the
candidate effects by a score test, refits the leading ones, chooses by BIC
confirmed on a held-out segment, and iterates. Writes ``DIR/diagnosis.json``
(effect, effects, ranking, gap_before, gap_after, where, parameters),
``DIR/model.toml`` (the augmented model; ``hydrajax predict DIR/model.toml
--input FILE --out OUT.csv`` evaluates it) and ``DIR/figures/``. Exit codes:
0 done, 2 invalid input.

A bench folder holds the curves ``leakage_full_range.txt``,
``pressure_gain.txt`` and ``flow_gain.txt``, and possibly more sweeps whose file
names start with a curve kind (``leakage_pm5mA_period20.txt``); the baseline is
the Chapter 4 leakage model, the rows are taken in file order at ``--rate``, and
one extra sweep is held out whole for confirmation.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..io.errors import DataError
from ..io.json_files import write_json
from ..io.schema import ConfigError
from ..units import QuantityError, to_si
from ..workflows.diagnosis import diagnose_bench_folder, diagnose_record_file
from ..workflows.diagnosis.model_files import (
    write_rig_model,
    write_valve_model,
)
from ..workflows.diagnosis.static import GAP_UNIT as BENCH_GAP_UNIT
from ..workflows.diagnosis.time_series import GAP_UNIT as SERIES_GAP_UNIT
from .config.rig import read_rig_source
from .figures.diagnosis import BENCH_UNITS, bench_figures, time_series_figures

#: Report entries written to ``diagnosis.json``, in this order.
REPORT_KEYS = ("effect", "effects", "pruned", "ranking", "gap_before", "gap_after",
               "gap_train_before", "gap_train_after", "channel_gap_before", "channel_gap_after",
               "where", "parameters", "baseline_parameters", "suspects", "alternatives",
               "score_level", "bic_threshold", "noise_floor_gap", "at_noise_floor", "substeps",
               "substep_check", "segments", "integration_error", "warnings", "dropped_rows",
               "clipped", "robust", "identifiability", "measured", "command", "holdout_curve", "rate")


def register(subparsers) -> None:
    doc = __doc__.split("\n\n")
    p = subparsers.add_parser("diagnose", help="find the effect the model is missing",
                              description=doc[1])
    p.add_argument("data", type=Path,
                   help="time-series record (t; xv or i; some of xp, P1, P2) or bench folder")
    p.add_argument("--rig", type=Path, default=None, help="rig TOML, or a circuit file of one valve and one cylinder (required for a CSV)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--effects", default=None, metavar="NAMES",
                   help="comma-separated candidate names (default: the whole library)")
    p.add_argument("--supply-pressure", default="2980 psi", metavar="PRESSURE",
                   help="bench folder: supply pressure P_S of the tests, a quantity with units "
                        "or a number in Pa (e.g. '2980 psi', '20.5 MPa'; default 2980 psi)")
    p.add_argument("--flow-pressure-drop", default="1000 psi", metavar="PRESSURE",
                   help="bench folder: valve pressure drop of the flow-gain test, with units "
                        "or in Pa (default 1000 psi)")
    p.add_argument("--rated-current", default="25 mA", metavar="CURRENT",
                   help="bench folder: rated current of the servovalve, with units or in A "
                        "(e.g. '25 mA'; default 25 mA)")
    p.add_argument("--rate", default="100 Hz", metavar="RATE",
                   help="bench folder: rows per second of the bench files, with units or in Hz "
                        "(default 100 Hz); 'none' treats the curves as static (no rate effects)")
    p.add_argument("--holdout-curve", default="default", metavar="NAME",
                   help="bench folder: curve (file stem) held out whole for confirmation "
                        "(default: the extra sweep with the most rows; 'none': no curve)")
    p.add_argument("--substeps", type=int, default=None, metavar="N",
                   help="time-series record: RK4 steps per sample interval in the fits (default: "
                        "the fewest that keep the baseline and each candidate within 0.25 sigma "
                        "of the exact solution, by step halving; rerun at more when the fitted "
                        "models are not)")
    p.add_argument("--segment-length", type=int, default=None, metavar="N",
                   help="time-series CSV: samples per multiple-shooting segment (default 4000; "
                        "at most 16 segments; a value >= the record's rows fits it by single "
                        "shooting)")
    p.add_argument("--drop-bad-rows", action="store_true",
                   help="time-series CSV: skip rows with an empty or non-finite (NaN, inf) cell "
                        "instead of refusing the file; diagnosis.json lists them")
    p.add_argument("--robust", action="store_true",
                   help="time-series CSV: down-weight outlying samples (Huber, beyond 3 robust "
                        "standard deviations of the calibrated baseline's residuals); "
                        "diagnosis.json gives the robust scale and lists the rows")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.set_defaults(func=run_diagnose)


def run_diagnose(args) -> int:
    names = args.effects.split(",") if args.effects else None
    try:
        if not args.data.exists():
            raise DataError(f"{args.data}: no such file or folder")
        if args.data.is_dir():
            return _run_bench(args, names)
        if args.rig is None:
            raise ConfigError(f"{args.data}: a time-series CSV needs --rig RIG.toml")
        return _run_series(args, names)
    except ValueError as e:  # DataError, ConfigError, QuantityError, ParameterError
        print(f"hydrajax diagnose: {e}", file=sys.stderr)
        return 2


def _report(rep) -> dict:
    return {k: rep[k] for k in REPORT_KEYS if k in rep}


def _run_series(args, names):
    if args.substeps is not None and args.substeps < 1:
        raise ConfigError(f"--substeps {args.substeps}: expected an integer >= 1")
    if args.segment_length is not None and args.segment_length < 2:
        raise ConfigError(f"--segment-length {args.segment_length}: expected an integer >= 2")
    rig_file, replaced = read_rig_source(args.rig)
    if replaced:
        print(f"{args.rig}: the record sets the command and the initial state; not used: "
              f"circuit.{', circuit.'.join(replaced)}")
    rep = diagnose_record_file(args.data, rig_file, effects=names, substeps=args.substeps,
                               segment_length=args.segment_length,
                               drop_bad_rows=args.drop_bad_rows, robust=args.robust, log=print)
    out = Path(args.out)
    write_json(out / "diagnosis.json", _report(rep) | {"data": str(args.data),
                                                      "rig": str(args.rig),
                                                      "gap_unit": SERIES_GAP_UNIT})
    write_rig_model(out / "model.toml", rep["rig"], rep["models"]["final"], rep["effects"],
                    rep["record"].command_column)
    if not args.no_figures:
        time_series_figures(out / "figures", rep["record"], rep)
    _print(rep)
    return 0


def _quantity(option, value, unit):
    try:
        return to_si(value, unit)
    except QuantityError as e:
        raise QuantityError(f"{option} {value!r}: {e}") from None


def _run_bench(args, names):
    for flag, given in (("--drop-bad-rows", args.drop_bad_rows), ("--robust", args.robust)):
        if given:
            raise ConfigError(f"{args.data}: {flag} applies to a time-series record; a bench "
                              "folder's curves are read whole and fitted by least squares")
    ps = _quantity("--supply-pressure", args.supply_pressure, "Pa")
    dpf = _quantity("--flow-pressure-drop", args.flow_pressure_drop, "Pa")
    rated = _quantity("--rated-current", args.rated_current, "A")
    rate = None if args.rate.strip().lower() == "none" else _quantity("--rate", args.rate, "Hz")
    held = None if args.holdout_curve.strip().lower() == "none" else args.holdout_curve
    rep = diagnose_bench_folder(args.data, ps, dpf, rated, effects=names, rate=rate,
                                holdout_curve=held, log=print)
    out = Path(args.out)
    doc = _report(rep) | {"data": str(args.data)} | {
        k: rep[k] for k in ("supply_pressure", "rated_current", "flow_pressure_drop", "sigma")
    } | {"gap_unit": BENCH_GAP_UNIT, "files": rep["files"]}
    write_json(out / "diagnosis.json", doc)
    write_valve_model(out / "model.toml", rep["models"]["final"], ps, rated, rep["effects"],
                      rate)
    if not args.no_figures:
        bench_figures(out / "figures", rep["curves"], rep)
    _print(rep)
    if rep["holdout_curve"] is not None:
        name = rep["holdout_curve"]
        curve = rep["curves"][name]
        f, unit = BENCH_UNITS[curve.kind]
        print(f"held-out curve {name}: rms {rep['channel_gap_before'][name] * curve.sigma * f:.4g}"
              f" -> {rep['channel_gap_after'][name] * curve.sigma * f:.4g} {unit} "
              "(baseline -> final)")
    return 0


def _print(rep):
    print(f"effect: {rep['effect']}; added: {rep['effects']}")
    print(f"gap before {rep['gap_before']:.4g} σ, after {rep['gap_after']:.4g} σ "
          "(held-out rms residual in noise standard deviations; 1 σ = the noise floor)")
    if rep.get("at_noise_floor", [False])[:1] == [True]:
        print(f"the baseline is at the noise floor (held-out gap ≤ {rep['noise_floor_gap']:.4g} σ, "
              "the 99.87 % bound of noise alone): nothing refitted"
              + (f"; significant but below the noise: {', '.join(rep['suspects'])}"
                 if rep["suspects"] else ""))
    for w in rep["where"]:
        print("  " + w["statement"])
    for w in rep.get("warnings", []):
        print(f"warning: {w}")
    ident = rep.get("identifiability") or {}
    if ident:
        print(f"calibration from {', '.join(rep['measured'])} (command {rep['command']}): "
              + "; ".join(f"{n} {v['verdict']} (±{100 * v['relative_standard_error']:.2g} %)"
                          if np.isfinite(v["relative_standard_error"]) else
                          f"{n} {v['verdict']}" for n, v in ident.items()))
