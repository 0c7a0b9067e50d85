"""``hydrajax fit`` and ``hydrajax predict`` for the grey-box actuator model (config ``kind = "actuator"``).

``fit`` reads the record named by ``[data] file`` (or ``--data FILE``), runs
:func:`hydrajax.workflows.actuator.run_study` and writes ``DIR/model.toml``
(the augmented model: every parameter, standard errors, effects, windows, rms
errors, data provenance), ``DIR/summary.json`` (the whole study) and
``DIR/figures/actuator_fit.png``.

``predict`` simulates the model from rest at the first row of an input CSV
with columns ``k`` and ``u`` (any length, time in steps of ``k``) and writes
the input columns, in file order, plus the simulated ``p`` (a measured ``p``
column of the input is kept as ``p_measured``).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

FORMAT = "hydrajax.fitted_actuator.v1"
KIND = "actuator"
DEFAULT_DATA = "../shared/data/hydraulic_actuator/actuator_train.csv"


class ActuatorConfigError(ValueError):
    """Invalid actuator configuration or model file; names the file and key."""


def _read(path: Path) -> dict:
    from .fit_cmd import _read_toml

    return _read_toml(path, ActuatorConfigError)


def is_actuator_config(raw: dict) -> bool:
    return raw.get("kind") == KIND


def is_actuator_model(path) -> bool:
    try:
        return _read(path).get("format") == FORMAT
    except ActuatorConfigError:
        return False


def _int(table, key, where, default=None):
    v = table.get(key, default)
    if not isinstance(v, int) or isinstance(v, bool):
        raise ActuatorConfigError(f"{where}: {key} = {v!r} must be an integer")
    return v


def _float(table, key, where, default=None):
    v = table.get(key, default)
    if v is None:
        raise ActuatorConfigError(f"{where}: missing key {key!r}")
    if not isinstance(v, int | float) or isinstance(v, bool):
        raise ActuatorConfigError(f"{where}: {key} = {v!r} must be a number")
    return float(v)


def load_actuator_config(path: Path, data_override: Path | None = None):
    """(data file, ActuatorStudySettings) from a ``kind = "actuator"`` configuration."""
    from .._checks import ParameterError
    from ..workflows.actuator import ActuatorStudySettings
    from ..workflows.fitting import FitSettings

    raw = _read(path)
    known = {"kind", "data", "windows", "simulation", "search", "fit"}
    extra = set(raw) - known
    if extra:
        raise ActuatorConfigError(f"{path}: unknown key(s)/table(s) {sorted(extra)}; expected "
                                  f"{sorted(known)}")
    data = Path(data_override) if data_override else Path(raw.get("data", {}).get(
        "file", DEFAULT_DATA))
    win = raw.get("windows", {})
    sim = raw.get("simulation", {})
    search = raw.get("search", {})
    fit = raw.get("fit")
    if fit is None:
        raise ActuatorConfigError(f"{path}: missing table [fit] (rtol, atol, max_steps)")
    try:
        fs = FitSettings(_float(fit, "rtol", f"{path}: [fit]"),
                         _float(fit, "atol", f"{path}: [fit]"),
                         _int(fit, "max_steps", f"{path}: [fit]"),
                         solver=fit.get("solver", "levenberg_marquardt"))
        kw = {}
        if "candidates" in search:
            kw["candidates"] = tuple(search["candidates"])
        settings = ActuatorStudySettings(
            _int(win, "fit_samples", f"{path}: [windows]", 384),
            _int(win, "selection_samples", f"{path}: [windows]", 288),
            _int(sim, "substeps", f"{path}: [simulation]", 2), fs,
            max_effects=_int(search, "max_effects", f"{path}: [search]", 3),
            bic_threshold=_float(search, "bic_threshold", f"{path}: [search]", 2.0), **kw)
    except ParameterError as e:
        raise ActuatorConfigError(f"{path}: {e}") from None
    return data, settings


# --- fit ---------------------------------------------------------------------------------


def run_actuator_fit(args) -> int:
    from ..io import DataError
    from ..workflows.actuator import read_actuator_record, run_study
    from .._checks import ParameterError

    try:
        data, settings = load_actuator_config(args.config, args.data)
        record = read_actuator_record(data)
        if len(record) <= settings.fit_samples:
            raise ActuatorConfigError(f"{data}: {len(record)} rows; [windows] fit_samples = "
                                      f"{settings.fit_samples} leaves no test window")
    except (ActuatorConfigError, DataError, ParameterError) as e:
        print(f"hydrajax fit: {e}", file=sys.stderr)
        return 2
    study = run_study(record, settings, progress=lambda m: print(m, file=sys.stderr))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_actuator_model(out / "model.toml", study, record, str(args.config))
    summary = study.as_dict()
    summary["data"] = {"file": record.path, "sha256": record.sha256, "rows": len(record)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    if not args.no_figures:
        draw_actuator_figure(out / "figures" / "actuator_fit.png", study, record)
    print(study.final.summary())
    print("effects added: " + (", ".join(study.effects) or "none"))
    print("free-simulation rms error [output unit]:")
    for w in ("fit", "test"):
        print(f"  {w:>4s} window: " + ", ".join(f"{k} {v:.4f}" for k, v in study.rms[w].items()))
    print(f"wrote {out / 'model.toml'}")
    return 0


def _toml(v) -> str:
    from .fit_cmd import _toml_value

    return _toml_value(v)


def write_actuator_model(path: Path, study, record, config: str) -> None:
    from ..workflows.actuator import parameter_values

    values = parameter_values(study.final.model)
    summary = study.final.as_dict()
    lines = ["# Fitted grey-box actuator model (valve + chamber + load, scaled units, time in",
             "# samples), written by `hydrajax fit`. See ActuatorBenchmarkSystem.",
             f"format = {_toml(FORMAT)}", 'model = "ActuatorBenchmarkSystem"',
             f"substeps = {study.settings.substeps}",
             f"effects = {_toml(list(study.effects))}", ""]
    lines += ["[parameters]"] + [f"{k} = {_toml(v)}" for k, v in values.items()] + [""]
    for n, p in summary["parameters"].items():
        lines += [f"[uncertainty.{n}]"] + [f"{k} = {_toml(v)}" for k, v in p.items()] + [""]
    lines += ["[fit]", f"converged = {_toml(summary['converged'])}",
              f"message = {_toml(summary['message'])}",
              f"num_steps = {summary['num_steps']}",
              f"unidentifiable = {_toml(summary['unidentifiable'])}",
              f"config = {_toml(config)}",
              f"windows = {_toml([0, study.settings.selection_samples, study.settings.fit_samples, len(record)])}",
              ""]
    lines += ["[rms.fit]"] + [f"{k} = {_toml(v)}" for k, v in study.rms["fit"].items()] + [""]
    lines += ["[rms.test]"] + [f"{k} = {_toml(v)}" for k, v in study.rms["test"].items()] + [""]
    lines += ["[data]", f"file = {_toml(record.path)}", f"sha256 = {_toml(record.sha256)}",
              f"rows = {len(record)}", ""]
    Path(path).write_text("\n".join(lines))


def read_actuator_model(path: Path):
    """(parameter values dict, substeps) from a model file written by ``hydrajax fit``."""
    from ..workflows.actuator.model import BASELINE_FIELDS

    raw = _read(path)
    if raw.get("format") != FORMAT:
        raise ActuatorConfigError(f"{path}: format = {raw.get('format')!r}; expected {FORMAT!r}")
    params = raw.get("parameters")
    if not isinstance(params, dict):
        raise ActuatorConfigError(f"{path}: missing table [parameters]")
    missing = [f for f in BASELINE_FIELDS if f not in params]
    if missing:
        raise ActuatorConfigError(f"{path}: [parameters] lacks {missing}")
    substeps = raw.get("substeps")
    if not isinstance(substeps, int) or substeps < 1:
        raise ActuatorConfigError(f"{path}: substeps = {substeps!r} must be an integer >= 1")
    return {k: float(v) for k, v in params.items()}, substeps


# --- predict -----------------------------------------------------------------------------


def run_actuator_predict(args) -> int:
    from .._checks import ParameterError
    from ..io import DataError
    from ..workflows.actuator import build_system, read_actuator_record, \
        simulate_output

    try:
        values, substeps = read_actuator_model(args.model)
        record = read_actuator_record(args.input, require_output=False)
        system = build_system(record.u, record.times, values)
    except (ActuatorConfigError, DataError, ParameterError) as e:
        print(f"hydrajax predict: {e}", file=sys.stderr)
        return 2
    p = simulate_output(system, record.times, substeps)
    if not np.all(np.isfinite(p)):
        print(f"hydrajax predict: the simulation of {args.input} became non-finite",
              file=sys.stderr)
        return 1
    # a measured p in the input is kept, renamed p_measured
    from .fit_cmd import write_prediction

    header = ["p_measured" if h == "p" else h for h in record.header]
    write_prediction(args.out, header, record.rows, {"p": p})
    return 0


# --- figure ------------------------------------------------------------------------------


def draw_actuator_figure(path: Path, study, record) -> None:
    """Measured vs baseline vs augmented vs ARX over the whole record, splits marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    k = record.k
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(12, 7), sharex=True)
    a1.plot(k, record.p, color="0.3", lw=1.2, label="measured")
    styles = {"arx": ("ARX", ":"), "baseline": ("baseline", "--"),
              "augmented": ("augmented (" + (", ".join(study.effects) or "none") + ")", "-")}
    for name, (label, ls) in styles.items():
        y = study.simulated[name]
        a1.plot(k, y, ls, lw=1, label=f"{label}, test rms {study.rms['test'][name]:.3f}")
        a2.plot(k, y - record.p, ls, lw=1, label=label)
    for ax in (a1, a2):
        ax.axvline(k[study.settings.fit_samples], color="k", lw=0.8)
        ax.axvline(k[study.settings.selection_samples], color="k", lw=0.5, ls=":")
    a1.set_ylabel("p [output unit]")
    a2.set_ylabel("simulated − measured")
    a2.set_xlabel("sample k")
    a1.legend(fontsize=8, loc="upper left")
    a1.set_title("free simulation from rest; fitted on k < "
                 f"{int(k[study.settings.fit_samples])} (solid line), test after")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
