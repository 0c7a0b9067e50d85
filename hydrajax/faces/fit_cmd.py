"""``hydrajax fit CONFIG --out DIR`` and ``hydrajax predict MODEL --input FILE --out FILE.csv``.

``fit`` reads a fit configuration (TOML, e.g. ``sweeps/fit_servovalve_bench.toml``),
the bench curves it names, fits the Chapter 4 leakage model to all curves
together and writes ``DIR/model.toml`` (parameters, uncertainties, misfit,
closed-form estimate, data provenance), ``DIR/summary.json`` and figures.
Relative data folders are resolved against the current directory; ``--data``
overrides the folder. A configuration with ``kind = "actuator"`` (e.g.
``sweeps/fit_actuator.toml``) fits the grey-box actuator model to a sampled
record instead (see ``hydrajax.faces.actuator_cmd``; ``--data`` overrides its
file). Exit codes: 0 done (also when the fit did not converge: the model file
says so), 2 invalid configuration or data.

``predict`` evaluates a fitted valve model at the currents of an input file (a
bench export or a CSV whose header names the unit, e.g. ``I [A]`` or
``Current (mA)``) and writes a CSV that keeps the input columns, in file order,
and adds ``Q_S [m^3/s]`` (internal leakage, ports blocked) and ``P_L [Pa]``
(load pressure, ports blocked) at the model's supply pressure. For a fitted
actuator model, the input CSV has columns ``k`` and ``u`` and the output adds
the simulated ``p`` (from rest at the first row).
"""

from __future__ import annotations

import csv
import json
import re
import sys
import tomllib
from pathlib import Path

import numpy as np

FORMAT = "hydrajax.fitted_valve.v1"
VALVE_FIELDS = ("supply_coefficients", "return_coefficients", "null_opening",
                "supply_leakage_gains", "return_leakage_gains", "transition_pressure")
CURVE_KINDS = {"leakage": "flow", "pressure_gain": "pressure", "flow_gain": "flow"}


class ConfigError(ValueError):
    """Invalid fit configuration; the message names the file and key."""


def register(subparsers) -> None:
    doc = __doc__.split("\n\n")
    p = subparsers.add_parser("fit", help="fit a model to data (TOML configuration)",
                              description=doc[1])
    p.add_argument("config", type=Path, help="fit configuration (e.g. sweeps/fit_servovalve_bench.toml)")
    p.add_argument("--out", type=Path, required=True, help="output folder (model.toml goes here)")
    p.add_argument("--data", type=Path, default=None,
                   help="data folder or file (overrides [data] folder or [data] file)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.set_defaults(func=run_fit)
    q = subparsers.add_parser("predict", help="evaluate a fitted model on new inputs",
                              description=doc[2])
    q.add_argument("model", type=Path, help="fitted model file (DIR/model.toml)")
    q.add_argument("--input", type=Path, required=True, help="input file (bench export or CSV)")
    q.add_argument("--out", type=Path, required=True, help="output CSV")
    q.add_argument("--column", default=None, help="input column holding the current "
                   "(default: the first column whose unit is a current)")
    q.add_argument("--initial-state", choices=("data", "model"), default="data",
                   help="diagnosed time-series model: start from the mean of the input's first "
                        "rows (data, default) or from the state fitted to the diagnosed record "
                        "(model, to reproduce the diagnosis on that record)")
    q.set_defaults(func=run_predict)


# --- configuration -----------------------------------------------------------------


def _q(cfg_path, key, value, unit):
    from ..units import QuantityError, to_si

    try:
        return to_si(value, unit)
    except QuantityError as e:
        raise ConfigError(f"{cfg_path}: [{key}]: {e}") from None


def _need(table, key, where):
    if key not in table:
        raise ConfigError(f"{where}: missing key {key!r}")
    return table[key]


def _read_toml(path: Path, error: type[ValueError] = ConfigError) -> dict:
    """The parsed TOML file, or ``error`` (default ConfigError) naming the file."""
    try:
        return tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as e:
        raise error(f"{path}: not valid TOML ({e})") from None


def load_fit_config(path: Path, data_override: Path | None = None) -> dict:
    """Parse and validate a fit configuration into SI numbers and paths."""
    raw = _read_toml(path)
    known = {"data", "conditions", "curves", "start", "fit", "model"}
    extra = set(raw) - known
    if extra:
        raise ConfigError(f"{path}: unknown table(s) {sorted(extra)}; expected {sorted(known)}")
    data = raw.get("data", {})
    folder = Path(data_override) if data_override else Path(data.get(
        "folder", "../shared/data/servovalve_bench"))
    cond = _need(raw, "conditions", str(path))
    ps = _q(path, "conditions.supply_pressure", _need(cond, "supply_pressure",
                                                      f"{path}: [conditions]"), "Pa")
    pr = _q(path, "conditions.return_pressure", cond.get("return_pressure", 0.0), "Pa")
    rated = _q(path, "conditions.rated_current", _need(cond, "rated_current",
                                                       f"{path}: [conditions]"), "A")
    curves = {}
    for name, table in _need(raw, "curves", str(path)).items():
        where = f"{path}: [curves.{name}]"
        kind = table.get("kind", name)
        if kind not in CURVE_KINDS:
            raise ConfigError(f"{where}: kind {kind!r} must be one of {sorted(CURVE_KINDS)}")
        sign = table.get("sign", 1)
        if sign not in (1, -1):
            raise ConfigError(f"{where}: sign = {sign!r} must be 1 or -1")
        unit = "Pa" if kind == "pressure_gain" else "m^3/s"
        dp = (_q(path, f"curves.{name}.pressure_drop", _need(table, "pressure_drop", where), "Pa")
              if kind == "flow_gain" else ps - pr)
        curves[name] = {"kind": kind, "file": folder / _need(table, "file", where),
                        "sigma": _q(path, f"curves.{name}.sigma", _need(table, "sigma", where),
                                    unit),
                        "sign": float(sign), "pressure_difference": dp}
    for kind in ("leakage", "pressure_gain", "flow_gain"):
        if kind not in {c["kind"] for c in curves.values()}:
            raise ConfigError(f"{path}: [curves] needs a {kind!r} curve")
    start = raw.get("start", {})
    starts = {"K": _q(path, "start.K", start.get("K", 1e-5), "m^3/(s Pa^0.5 A)"),
              "x0": _q(path, "start.x0", start.get("x0", 1e-4), "A"),
              "k": _q(path, "start.k", start.get("k", 0.3), "1")}
    fit = _need(raw, "fit", str(path))
    settings = {k: _need(fit, k, f"{path}: [fit]") for k in ("rtol", "atol", "max_steps")}
    settings["solver"] = fit.get("solver", "levenberg_marquardt")
    return {"path": str(path), "folder": folder, "supply_pressure": ps, "return_pressure": pr,
            "rated_current": rated, "curves": curves, "start": starts, "settings": settings}


# --- fit -------------------------------------------------------------------------------


def run_fit(args) -> int:
    from ..io import DataError as BenchDataError, read_bench_curve
    from .._checks import ParameterError
    from .actuator_cmd import is_actuator_config, run_actuator_fit

    try:
        if is_actuator_config(_read_toml(args.config)):  # kind = "actuator"
            return run_actuator_fit(args)
        cfg = load_fit_config(args.config, args.data)
        if not cfg["folder"].is_dir():
            raise ConfigError(f"{args.config}: data folder {cfg['folder']} does not exist "
                              "(set [data] folder or pass --data DIR)")
        read = {n: read_bench_curve(c["file"], expect_x="current",
                                    expect_y=CURVE_KINDS[c["kind"]])
                for n, c in cfg["curves"].items()}
    except (ConfigError, BenchDataError, ParameterError) as e:
        print(f"hydrajax fit: {e}", file=sys.stderr)
        return 2
    out = fit_bench(cfg, read, args.out, figures=not args.no_figures)
    print(out["summary_text"])
    print(f"wrote {args.out / 'model.toml'}")
    return 0


def fit_bench(cfg: dict, read: dict, out_dir: Path, figures: bool = True) -> dict:
    """Fit, write ``model.toml``/``summary.json`` (and figures); return the summary."""
    from ..components.valves.identification import LeakageParameters
    from ..workflows.fitting import FitSettings, fit
    from ..workflows.fitting import leakage as lk
    from ..workflows.fitting.bench import (
        BenchCurveData,
        closed_form_from_curves,
        describe_misfit,
    )

    curves = {n: BenchCurveData(c["kind"], read[n].x, read[n].y, c["sigma"],
                                c["pressure_difference"], c["sign"], n)
              for n, c in cfg["curves"].items()}
    by_kind = {c.kind: c for c in curves.values()}
    s = cfg["start"]
    start = lk.symmetric_model(LeakageParameters(s["K"], s["x0"], s["k"]))
    settings = FitSettings(float(cfg["settings"]["rtol"]), float(cfg["settings"]["atol"]),
                           int(cfg["settings"]["max_steps"]), solver=cfg["settings"]["solver"])
    result = fit(start, lk.symmetric_parameters(), [c.channel() for c in curves.values()],
                 settings)
    cf, cf_inputs, cf_error = closed_form_from_curves(by_kind, cfg["rated_current"])
    misfit = {n: describe_misfit(c, result.model, cfg["rated_current"])
              for n, c in curves.items()}
    cf_rms = ({n: float(np.sqrt(np.mean((np.asarray(c.predict(lk.symmetric_model(cf)))
                                         - c.y) ** 2))) for n, c in curves.items()}
              if cf is not None else None)
    summary = result.as_dict()
    summary.update({
        "misfit": misfit,
        "closed_form": ({"K": float(cf.flow_gain), "x0": float(cf.null_opening),
                         "k": float(cf.leakage_gain), "rms": cf_rms, "inputs": cf_inputs}
                        if cf is not None else {"error": cf_error, "inputs": cf_inputs}),
        "data": [{"name": n, "file": read[n].path, "sha256": read[n].sha256,
                  "points": int(read[n].x.size), "x_column": read[n].x_column,
                  "y_column": read[n].y_column,
                  "header_units": [read[n].x_header_unit, read[n].y_header_unit]}
                 for n in curves],
        "config": cfg["path"],
    })
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_model_file(out_dir / "model.toml", result, cfg, summary)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    text = [result.summary()]
    if cf is not None:
        text.append(f"closed form (4.13, 4.14, 4.16): K = {float(cf.flow_gain):.6g}, "
                    f"x0 = {float(cf.null_opening):.6g} A, k = {float(cf.leakage_gain):.6g}; "
                    "rms " + ", ".join(f"{n}: {v:.4g}" for n, v in cf_rms.items()))
    else:
        text.append(f"closed form (4.13, 4.14, 4.16) not available: {cf_error}")
    summary["summary_text"] = "\n".join(text)
    if figures:
        draw_figures(out_dir / "figures", curves, result.model,
                     lk.symmetric_model(cf) if cf is not None else None,
                     LeakageParameters(*[float(v) for v in result.estimates]),
                     cfg["supply_pressure"] - cfg["return_pressure"], cfg["rated_current"])
    return summary


# --- model file ------------------------------------------------------------------------


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        v = float(v)
        if np.isnan(v):
            return "nan"
        if np.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple | np.ndarray):
        return "[" + ", ".join(_toml_value(x) for x in np.asarray(v, dtype=object).tolist()) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _table(name, items) -> list[str]:
    lines = [f"[{name}]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in items.items()]
    return lines + [""]


def write_model_file(path: Path, result, cfg: dict, summary: dict) -> None:
    valve = result.model.valve
    lines = ["# Fitted servovalve leakage model (thesis Chapter 4, eqs. 4.4-4.12), written by",
             "# `hydrajax fit`. All values in SI units; the valve input x is the current [A].",
             f"format = {_toml_value(FORMAT)}", 'model = "LeakyServovalve"',
             'input_unit = "A"', ""]
    lines += _table("valve", {f: np.asarray(getattr(valve, f), float).tolist()
                              if np.ndim(getattr(valve, f)) else float(getattr(valve, f))
                              for f in VALVE_FIELDS})
    lines += _table("conditions", {"supply_pressure": cfg["supply_pressure"],
                                   "return_pressure": cfg["return_pressure"],
                                   "rated_current": cfg["rated_current"]})
    for n, p in summary["parameters"].items():
        lines += _table(f"parameters.{n}", p)
    lines += _table("fit", {k: summary[k] for k in ("converged", "message", "num_steps", "cost",
                                                     "reduced_chi2", "num_residuals", "rank")}
                    | {"solver": cfg["settings"]["solver"], "config": cfg["path"],
                       "unidentifiable": summary["unidentifiable"],
                       "parameter_names": list(result.names),
                       "correlation": np.nan_to_num(np.asarray(summary["correlation"])).tolist()})
    lines += _table("fit.rms", summary["channel_rms"])
    cf = summary["closed_form"]
    lines += _table("closed_form", {k: v for k, v in cf.items() if k not in ("rms", "inputs")})
    lines += _table("closed_form.inputs", cf["inputs"])
    if cf.get("rms"):
        lines += _table("closed_form.rms", cf["rms"])
    for d in summary["data"]:
        lines += ["[[data]]"] + [f"{k} = {_toml_value(v)}" for k, v in d.items()] + [""]
    Path(path).write_text("\n".join(lines))


def read_model_file(path: Path):
    """(LeakyServovalve, Supply) from a ``model.toml`` written by ``hydrajax fit``."""
    from .. import LeakyServovalve, Supply

    raw = _read_toml(path)
    if raw.get("format") != FORMAT:
        raise ConfigError(f"{path}: format = {raw.get('format')!r}; expected {FORMAT!r} "
                          "(a file written by `hydrajax fit`)")
    v = _need(raw, "valve", str(path))
    valve = LeakyServovalve(*[np.asarray(_need(v, f, f"{path}: [valve]"), float)
                              for f in VALVE_FIELDS])
    c = _need(raw, "conditions", str(path))
    return valve, Supply(float(c["supply_pressure"]), float(c.get("return_pressure", 0.0)))


# --- predict ---------------------------------------------------------------------------

_CSV_UNIT = re.compile(r"^\s*(?P<label>.*?)\s*[\[(](?P<unit>[^\])]*)[\])]\s*$")


def _read_input(path: Path, column: str | None):
    """(header, rows (list of lists of str), current [A] as array)."""
    from ..io import is_bench_file, read_bench_curve
    from ..units import registry

    if is_bench_file(path):
        c = read_bench_curve(path, expect_x="current")
        header = [c.x_column, c.y_column]
        rows = [[repr(float(a)), repr(float(b))] for a, b in zip(c.x, c.y)]
        return header, rows, c.x
    with open(path, newline="") as f:
        table = list(csv.reader(f))
    if not table or not any(cell.strip() for cell in table[0]):
        raise ConfigError(f"{path}: the file is empty; expected a CSV header such as 'I [A]'")
    header, rows = table[0], [r for r in table[1:] if any(cell.strip() for cell in r)]
    ureg = registry()
    chosen = None
    for i, name in enumerate(header):
        if column is not None and name != column:
            continue
        m = _CSV_UNIT.match(name)
        if not m:
            if column is not None:
                raise ConfigError(f"{path}, column {name!r}: no unit in the header "
                                  "(expected e.g. 'I [A]')")
            continue
        try:
            q = ureg.Quantity(1.0, m.group("unit"))
        except Exception:
            raise ConfigError(f"{path}, column {name!r}: unknown unit {m.group('unit')!r}") from None
        if str(q.dimensionality) != "[current]":
            if column is not None:
                raise ConfigError(f"{path}, column {name!r}: unit {m.group('unit')!r} is not a "
                                  "current (expected A or mA)")
            continue
        chosen = (i, float(q.to("A").magnitude))
        break
    if chosen is None:
        what = f"column {column!r}" if column else "column whose unit is a current"
        raise ConfigError(f"{path}: no {what} in the header {header}")
    i, factor = chosen
    xs = []
    for n, r in enumerate(rows, start=2):
        try:
            xs.append(float(r[i]) * factor)
        except (ValueError, IndexError):
            raise ConfigError(f"{path}, line {n}, column {header[i]!r}: cannot read "
                              f"{r[i] if i < len(r) else ''!r} as a number") from None
    return header, rows, np.asarray(xs)


def run_predict(args) -> int:
    from ..io import DataError as BenchDataError
    from .._checks import ParameterError
    from .actuator_cmd import is_actuator_model, run_actuator_predict
    from .diagnose_cmd import is_diagnosed_model, run_predict_diagnosed

    if is_diagnosed_model(args.model):  # written by `hydrajax diagnose`
        return run_predict_diagnosed(args)
    if args.initial_state != "data":
        print(f"hydrajax predict: {args.model}: --initial-state applies to models written by "
              "`hydrajax diagnose` from a time series only", file=sys.stderr)
        return 2
    if is_actuator_model(args.model):  # a fitted actuator model: simulate the input file
        return run_actuator_predict(args)
    try:
        valve, supply = read_model_file(args.model)
        header, rows, x = _read_input(args.input, args.column)
    except (ConfigError, BenchDataError, ParameterError) as e:
        print(f"hydrajax predict: {e}", file=sys.stderr)
        return 2
    from ..workflows.fitting import ValveTestModel

    model = ValveTestModel(valve)
    q = np.asarray(model.internal_leakage(x, supply))
    p = np.asarray(model.load_pressure(x, supply))
    write_prediction(args.out, header, rows, {"Q_S [m^3/s]": q, "P_L [Pa]": p})
    return 0


def write_prediction(path, header, rows, predicted: dict) -> None:
    """CSV of the input rows as read, in file order (short rows padded), plus one
    column per predicted quantity (name → values, one per row)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = list(header)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header + list(predicted))
        for i, r in enumerate(rows):
            w.writerow(list(r) + [""] * (len(header) - len(r))
                       + [repr(float(v[i])) for v in predicted.values()])
    print(f"wrote {path} ({len(rows)} rows)")


# --- figures -------------------------------------------------------------------------------


def draw_figures(folder: Path, curves, fitted, closed_form, params, pressure_difference,
                 rated_current) -> None:
    """Measured and modelled curves (like thesis Figs. 4.5-4.6) and the sensitivities."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..workflows.fitting import leakage as lk

    folder.mkdir(parents=True, exist_ok=True)
    scale = {"leakage": (1 / 6.30901964e-5, "GPM"), "flow_gain": (1 / 6.30901964e-5, "GPM"),
             "pressure_gain": (1 / 6894.757293168361, "psi")}
    fig, axes = plt.subplots(1, len(curves), figsize=(5 * len(curves), 4))
    for ax, (name, c) in zip(np.atleast_1d(axes), curves.items()):
        f, u = scale[c.kind]
        order = np.argsort(c.x)
        ax.plot(1e3 * c.x, f * c.y, ".", ms=1, color="0.6", label="measured")
        ax.plot(1e3 * c.x[order], f * np.asarray(c.predict(fitted))[order], "-", label="least squares")
        if closed_form is not None:
            ax.plot(1e3 * c.x[order], f * np.asarray(c.predict(closed_form))[order], "--",
                    label="closed form (4.13-4.16)")
        ax.set_xlabel("input current [mA]")
        ax.set_ylabel(f"{name} [{u}]")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(folder / "bench_curves.png", dpi=120)
    plt.close(fig)

    x = np.linspace(-0.4 * rated_current, 0.4 * rated_current, 801)
    s = lk.sensitivities(params, x, pressure_difference)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    for k in ("dQ_S/dlnK", "dQ_S/dlnx0", "dQ_S/dlnk"):
        a1.plot(1e3 * x, np.asarray(s[k]), label=k.replace("dQ_S/dln", "θ ∂Q_S/∂"))
    for k in ("dP_L/dlnx0", "dP_L/dlnk"):
        a2.plot(1e3 * x, np.asarray(s[k]), label=k.replace("dP_L/dln", "θ ∂P_L/∂"))
    a1.set_ylabel("[m³/s]")
    a2.set_ylabel("[Pa]")
    for a in (a1, a2):
        a.set_xlabel("input current [mA]")
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(folder / "sensitivities.png", dpi=120)
    plt.close(fig)
