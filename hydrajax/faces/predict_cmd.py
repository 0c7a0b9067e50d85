"""``hydrajax predict MODEL --input FILE --out FILE.csv``: evaluate a model file on new inputs.

``predict`` evaluates a model file written by ``hydrajax fit`` or ``hydrajax
diagnose`` (its ``format`` key says which) on the inputs of a file and writes a
CSV that keeps the input's columns exactly as read, in file order, and adds each
predicted quantity as ``<quantity>_predicted [<SI unit>]``. A fitted servovalve
takes the currents of a bench export or of a CSV whose header names the unit
(``I [A]``, ``Current (mA)``; ``--column`` picks one) and adds
``Q_S_predicted [m^3/s]`` (internal leakage) and ``P_L_predicted [Pa]`` (load
pressure), ports blocked, at the model's supply pressure; a diagnosed valve
model with a rate effect simulates the rows in file order at ``--rate`` (or the
rate of the files it was diagnosed on). A fitted actuator
takes a CSV with columns ``k`` and ``u`` and adds ``p_predicted [output unit]``,
simulated from rest at the first row. A fitted circuit takes a CSV with a
time column ``t`` [s] (``--column`` names another; ``--rate`` for rows at equal
intervals from t = 0) and adds the output of every channel it was fitted to,
simulated from the circuit's initial state at t = 0. Exit codes: 0 done, 2 invalid model file,
input or option.
"""

from __future__ import annotations

import sys
from pathlib import Path

from .._checks import ParameterError
from ..io.errors import DataError
from ..io.model_files import PredictOptions, format_of
from ..io.schema import ConfigError
from ..io.tables import write_prediction
from ..workflows import actuator as _actuator_formats  # noqa: F401  (registers its format)
from ..workflows import diagnosis as _diagnosis_formats  # noqa: F401  (registers its formats)
from ..workflows.fitting import servovalve_bench as _valve_format  # noqa: F401  (registers it)
from .config import circuit_fit as _circuit_format  # noqa: F401  (registers it)


def register(subparsers) -> None:
    p = subparsers.add_parser("predict", help="evaluate a fitted or diagnosed model on new inputs",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("model", type=Path, help="model file (DIR/model.toml of `hydrajax fit` or "
                   "`hydrajax diagnose`)")
    p.add_argument("--input", type=Path, required=True, help="input file (bench export or CSV)")
    p.add_argument("--out", type=Path, required=True, help="output CSV")
    p.add_argument("--column", default=None, help="servovalve model: input column holding the "
                   "current (default: the first column whose unit is a current); fitted "
                   "circuit: the time column (default t)")
    p.add_argument("--initial-state", choices=("data", "model"), default="data",
                   help="diagnosed time-series model: start from the mean of the input's first "
                        "rows (data, default) or from the state fitted to the diagnosed record "
                        "(model, to reproduce the diagnosis on that record)")
    p.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="sample rate [Hz] of an input without a time column (a time-series "
                        "model, or a diagnosed valve model whose rows are simulated in order)")
    p.set_defaults(func=run_predict)


def run_predict(args) -> int:
    options = PredictOptions(column=args.column, initial_state=args.initial_state,
                             rate=args.rate)
    try:
        model_format = format_of(args.model)
        prediction = model_format.predict(args.model, args.input, options)
        write_prediction(args.out, prediction)
    except (ConfigError, DataError, ParameterError) as e:
        print(f"hydrajax predict: {e}", file=sys.stderr)
        return 2
    print(f"wrote {args.out} ({len(prediction.rows)} rows)")
    if prediction.status:
        print(prediction.status)
    return 0
