"""``hydrajax diagnose DATA.csv --rig RIG.toml --out DIR`` and ``hydrajax diagnose BENCH_FOLDER --out DIR``.

Calibrates the baseline, locates where the residuals concentrate, ranks the
candidate effects by a score test, refits the leading ones, chooses by BIC
confirmed on a held-out segment, and iterates. Writes ``DIR/diagnosis.json``
(effect, effects, ranking, gap_before, gap_after, where, parameters),
``DIR/model.toml`` (the augmented model; ``hydrajax predict DIR/model.toml
--input FILE --out OUT.csv`` evaluates it) and ``DIR/figures/``. Exit codes:
0 done, 2 invalid input.

A bench folder holds the static curves ``leakage_full_range.txt``,
``pressure_gain.txt`` and ``flow_gain.txt``; the baseline is the Chapter 4
leakage model.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

PSI = 6894.757293168361
GPM = 3.785411784e-3 / 60
SYSTEM_FORMAT = "hydrajax.diagnosed_rig.v1"
STATIC_FORMAT = "hydrajax.diagnosed_valve.v1"
BENCH_FILES = {"leakage": "leakage_full_range.txt", "pressure_gain": "pressure_gain.txt",
               "flow_gain": "flow_gain.txt"}


def register(subparsers) -> None:
    doc = __doc__.split("\n\n")
    p = subparsers.add_parser("diagnose", help="find the effect the model is missing",
                              description=doc[1])
    p.add_argument("data", type=Path, help="time-series CSV (t, xv, xp, P1, P2) or bench folder")
    p.add_argument("--rig", type=Path, default=None, help="rig TOML (required for a CSV)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--effects", default=None,
                   help="comma-separated candidate names (default: the whole library)")
    p.add_argument("--supply-pressure", default="2980 psi", help="bench: P_S (default 2980 psi)")
    p.add_argument("--flow-pressure-drop", default="1000 psi",
                   help="bench: valve drop of the flow test (default 1000 psi)")
    p.add_argument("--rated-current", default="25 mA", help="bench: rated current (default 25 mA)")
    p.add_argument("--substeps", type=int, default=None,
                   help="time series: RK4 steps per sample interval in the fits (default: "
                        "8, more for a coarse sampling of a fast rig)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.set_defaults(func=run_diagnose)


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    return str(o)


def _clean(rep):
    keep = ("effect", "effects", "pruned", "ranking", "gap_before", "gap_after", "gap_train_before",
            "gap_train_after", "channel_gap_before", "channel_gap_after", "where", "parameters",
            "baseline_parameters", "suspects", "alternatives", "score_level", "bic_threshold",
            "substeps", "integration_error", "warnings")
    return {k: rep[k] for k in keep if k in rep}


def run_diagnose(args) -> int:
    from ..workflows.diagnosis.data import DataError

    names = args.effects.split(",") if args.effects else None
    try:
        if args.data.is_dir():
            return _run_bench(args, names)
        if args.rig is None:
            raise DataError(f"{args.data}: a time-series CSV needs --rig RIG.toml")
        return _run_series(args, names)
    except (DataError, ValueError) as e:
        print(f"hydrajax diagnose: {e}", file=sys.stderr)
        return 2


def _run_series(args, names):
    from ..workflows.diagnosis import diagnose_time_series
    from ..workflows.diagnosis.data import DataError, read_rig, read_time_series

    if args.substeps is not None and args.substeps < 1:
        raise DataError(f"--substeps {args.substeps}: expected an integer >= 1")
    rig = read_rig(args.rig)
    data = read_time_series(args.data, supply_pressure=rig.PS)
    rep = diagnose_time_series(data, rig, effects=names, substeps=args.substeps, log=print)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    doc = _clean(rep) | {"data": str(args.data), "rig": str(args.rig),
                         "gap_unit": "noise-normalised rms over x_p, P_1, P_2 on the held-out "
                                     "segment (1 = noise floor)"}
    (out / "diagnosis.json").write_text(json.dumps(doc, indent=2, default=_json_default))
    write_system_model(out / "model.toml", rig, rep["models"]["final"], rep)
    if not args.no_figures:
        draw_series(out / "figures", data, rep)
    _print(rep)
    return 0


def _run_bench(args, names):
    from ..units import QuantityError, to_si
    from ..io import read_bench_curve
    from ..workflows.diagnosis.data import DataError
    from ..workflows.diagnosis.static import StaticCurve, diagnose_static

    try:
        ps = to_si(args.supply_pressure, "Pa")
        dpf = to_si(args.flow_pressure_drop, "Pa")
        rated = to_si(args.rated_current, "A")
    except QuantityError as e:
        raise DataError(f"hydrajax diagnose: {e}") from None
    curves, read = {}, {}
    sig = {"leakage": 0.005 * GPM, "pressure_gain": 30 * PSI, "flow_gain": 0.02 * GPM}
    for kind, fname in BENCH_FILES.items():
        f = args.data / fname
        if not f.exists():
            raise DataError(f"{args.data}: missing bench file {fname!r} (needed: "
                            f"{sorted(BENCH_FILES.values())})")
        try:
            c = read_bench_curve(f, expect_x="current",
                                 expect_y="pressure" if kind == "pressure_gain" else "flow")
        except DataError as e:
            raise DataError(str(e)) from None
        read[kind] = c
        curves[kind] = StaticCurve(kind, c.x, c.y, sig[kind],
                                   dpf if kind == "flow_gain" else ps,
                                   -1.0 if kind == "flow_gain" else 1.0)
    rep = diagnose_static(curves, rated, effects=names, log=print)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    doc = _clean(rep) | {"data": str(args.data), "supply_pressure": ps, "rated_current": rated,
                         "flow_pressure_drop": dpf, "sigma": sig,
                         "gap_unit": "rms of (model - measured)/sigma over all curves on the "
                                     "held-out rows (every 5th row)",
                         "files": {k: {"path": c.path, "sha256": c.sha256} for k, c in read.items()}}
    (out / "diagnosis.json").write_text(json.dumps(doc, indent=2, default=_json_default))
    write_static_model(out / "model.toml", rep["models"]["final"], ps, rated, rep)
    if not args.no_figures:
        draw_static(out / "figures", curves, rep)
    _print(rep)
    return 0


def _print(rep):
    print(f"effect: {rep['effect']}; added: {rep['effects']}")
    print(f"gap before {rep['gap_before']:.4g}, after {rep['gap_after']:.4g} (held-out)")
    for w in rep["where"]:
        print("  " + w["statement"])
    for w in rep.get("warnings", []):
        print(f"warning: {w}")


# --- model files -----------------------------------------------------------------


def _toml(v):
    from .fit_cmd import _toml_value

    return _toml_value(v)


def write_system_model(path, rig, model, rep):
    import dataclasses

    lines = ["# Augmented rig model written by `hydrajax diagnose` (SI units).",
             f"format = {_toml(SYSTEM_FORMAT)}", "", "[rig]"]
    for f in dataclasses.fields(rig):
        v = getattr(rig, f.name)
        lines.append(f"{f.name} = {_toml(list(v) if isinstance(v, tuple) else v)}")
    lines += ["", "[model]"]
    fields = {"alpha": model.flow_coefficient, "beta": model.cylinder.bulk_modulus,
              "b": model.load.damping, "m": model.load.mass, "k": model.load.stiffness,
              "lap": model.lap, "null_opening": model.null_opening,
              "leakage_gain": model.leakage_gain,
              "cylinder_leakage": model.cylinder.leakage_coefficient,
              "coulomb_friction": model.cylinder.coulomb_friction,
              "air_content": model.air_content, "spool_time_constant": model.spool_time_constant}
    lines += [f"{k} = {_toml(float(np.asarray(v)))}" for k, v in fields.items()]
    lines += [f"spool_lag = {_toml(bool(model.spool_lag))}",
              f"effects = {_toml(list(rep['effects']))}", "",
              "# the state at the first row fitted to the diagnosed record",
              "# (`predict --initial-state model`)", "[initial]"]
    p0 = np.broadcast_to(np.asarray(model.initial_pressures, float), (2,))
    lines += [f"x_p = {_toml(float(np.asarray(model.initial_position)))}",
              f"v_p = {_toml(float(np.asarray(model.initial_velocity)))}",
              f"P_1 = {_toml(float(p0[0]))}", f"P_2 = {_toml(float(p0[1]))}", ""]
    Path(path).write_text("\n".join(lines) + "\n")


def write_static_model(path, model, ps, rated, rep):
    from .fit_cmd import VALVE_FIELDS

    v = model.test.valve
    lines = ["# Augmented servovalve model written by `hydrajax diagnose` (Chapter 4 leakage",
             "# model plus the effects found). SI units; the valve input is the current [A].",
             f"format = {_toml(STATIC_FORMAT)}", "", "[valve]"]
    for f in VALVE_FIELDS:
        a = np.asarray(getattr(v, f), float)
        lines.append(f"{f} = {_toml(a.tolist() if a.ndim else float(a))}")
    lines += ["", "[effects]", f"null_bias = {_toml(float(model.null_bias))}",
              f"hysteresis = {_toml(float(model.hysteresis))}",
              f"pilot_leakage = {_toml(float(model.pilot_leakage))}",
              f"added = {_toml(list(rep['effects']))}", "", "[conditions]",
              f"supply_pressure = {_toml(float(ps))}", "return_pressure = 0.0",
              f"rated_current = {_toml(float(rated))}", ""]
    Path(path).write_text("\n".join(lines) + "\n")


def is_diagnosed_model(path) -> bool:
    import tomllib

    try:
        raw = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError):
        return False
    return raw.get("format") in (SYSTEM_FORMAT, STATIC_FORMAT)


def run_predict_diagnosed(args) -> int:
    """``hydrajax predict`` for a model written by ``hydrajax diagnose``."""
    import csv
    import tomllib

    raw = tomllib.loads(Path(args.model).read_text())
    if raw["format"] == STATIC_FORMAT:
        if args.initial_state != "data":
            print(f"hydrajax predict: {args.model}: --initial-state applies to time-series "
                  "models only (this is a static valve model)", file=sys.stderr)
            return 2
        return _predict_static(args, raw)
    from ..kernel.simulate import simulate
    from ..workflows.diagnosis.data import DataError, read_time_series
    from ..workflows.diagnosis.rig import Rig
    from ..workflows.diagnosis.records import REFERENCE_SETTINGS

    r = dict(raw["rig"])
    r["fit"] = tuple(r["fit"])
    rig = Rig(**r)
    try:
        data = read_time_series(args.input, supply_pressure=rig.PS)
    except DataError as e:
        print(f"hydrajax predict: {e}", file=sys.stderr)
        return 2
    m = raw["model"]
    plant = _system_from(rig, m, data)
    import jax.numpy as jnp

    if args.initial_state == "model":
        import equinox as eqx

        x0 = raw.get("initial")
        if not isinstance(x0, dict) or not {"x_p", "v_p", "P_1", "P_2"} <= set(x0):
            print(f"hydrajax predict: {args.model}: --initial-state model needs an [initial] "
                  "table with x_p, v_p, P_1, P_2 (written by `hydrajax diagnose`)",
                  file=sys.stderr)
            return 2
        plant = eqx.tree_at(lambda p: (p.initial_position, p.initial_velocity,
                                       p.initial_pressures), plant,
                            (jnp.asarray(float(x0["x_p"])), jnp.asarray(float(x0["v_p"])),
                             jnp.asarray([float(x0["P_1"]), float(x0["P_2"])])))

    res = simulate(plant, jnp.asarray(data.t - data.t[0]), REFERENCE_SETTINGS)
    y = np.asarray(res.states)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "xv", "xp", "P1", "P2"])
        for i in range(data.t.size):
            w.writerow([repr(float(data.t[i])), repr(float(data.xv[i]))]
                       + [repr(float(y[i, k])) for k in (0, 2, 3)])
    print(f"wrote {args.out} ({data.t.size} rows; status {int(res.status)})")
    return 0


def _system_from(rig, m, data):
    import equinox as eqx
    import jax.numpy as jnp

    from ..workflows.diagnosis.time_series import plant_for

    plant = plant_for(rig, data)
    vals = {"flow_coefficient": m["alpha"], "lap": m["lap"], "null_opening": m["null_opening"],
            "leakage_gain": m["leakage_gain"], "air_content": m["air_content"],
            "spool_time_constant": m["spool_time_constant"]}
    for k, v in vals.items():
        plant = eqx.tree_at(lambda p, k=k: getattr(p, k), plant, jnp.asarray(float(v)))
    plant = eqx.tree_at(lambda p: (p.cylinder.bulk_modulus, p.cylinder.leakage_coefficient,
                                   p.cylinder.coulomb_friction, p.load.damping, p.load.mass,
                                   p.load.stiffness), plant,
                        tuple(jnp.asarray(float(m[k])) for k in (
                            "beta", "cylinder_leakage", "coulomb_friction", "b", "m", "k")))
    if m.get("spool_lag"):
        import dataclasses

        plant = dataclasses.replace(plant, spool_lag=True)
    return plant


def _predict_static(args, raw):

    from .. import LeakyServovalve
    from ..components.supply import Supply
    from ..workflows.fitting import ValveTestModel
    from ..workflows.fitting.bench import sweep_direction
    from ..workflows.diagnosis.static import StaticBenchModel
    from .fit_cmd import VALVE_FIELDS, ConfigError, _read_input

    try:
        header, rows, x = _read_input(args.input, args.column)
    except ConfigError as e:
        print(f"hydrajax predict: {e}", file=sys.stderr)
        return 2
    v = raw["valve"]
    valve = LeakyServovalve(*[np.asarray(v[f], float) for f in VALVE_FIELDS])
    e = raw["effects"]
    model = StaticBenchModel(ValveTestModel(valve), e["null_bias"], e["hysteresis"],
                             e["pilot_leakage"])
    sup = Supply(float(raw["conditions"]["supply_pressure"]), 0.0)
    d = sweep_direction(x)
    q = np.asarray(model.leakage(x, d, sup))
    p = np.asarray(model.load_pressure(x, d, sup))
    from .fit_cmd import write_prediction

    write_prediction(args.out, header, rows, {"Q_S [m^3/s]": q, "P_L [Pa]": p})
    return 0


# --- figures ------------------------------------------------------------------------


def draw_series(folder, data, rep):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    ch = rep["channel"]
    base = np.asarray(ch.predict(rep["models"]["baseline"]))
    fin = np.asarray(ch.predict(rep["models"]["final"]))
    obs = data.observed
    held = rep["heldout"][:, 0]
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for k, (ax, nm, sc, u) in enumerate(zip(axes, ("x_p", "P_1", "P_2"), (1e3, 1e-5, 1e-5),
                                           ("mm", "bar", "bar"))):
        ax.plot(data.t, sc * obs[:, k], ".", ms=2, color="0.5", label="measured")
        ax.plot(data.t, sc * base[:, k], "-", lw=1, label="baseline")
        ax.plot(data.t, sc * fin[:, k], "--", lw=1,
                label="augmented: " + (", ".join(rep["effects"]) or "none"))
        if np.any(held):
            ax.axvspan(data.t[held][0], data.t[-1], color="0.9", zorder=0)
        ax.set_ylabel(f"{nm} [{u}]")
    axes[0].legend(fontsize=8)
    axes[0].set_title("measured vs baseline vs augmented (shaded: held-out segment)")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(folder / "overlay.png", dpi=110)
    plt.close(fig)
    _draw_where(folder, rep)


def _draw_where(folder, rep):
    import matplotlib.pyplot as plt

    w = [f for f in rep["where"] if np.isfinite(f.get("ratio", np.nan))]
    if not w:
        return
    fig, ax = plt.subplots(figsize=(9, 0.5 + 0.5 * len(w)))
    y = np.arange(len(w))
    ax.barh(y - 0.2, [100 * f["energy_share"] for f in w], 0.4, label="residual energy")
    ax.barh(y + 0.2, [100 * f["sample_share"] for f in w], 0.4, label="samples")
    ax.set_yticks(y, [f"{f['channel']}: {f['region']}" for f in w], fontsize=7)
    ax.set_xlabel("%")
    ax.legend(fontsize=8)
    ax.invert_yaxis()
    fig.tight_layout()
    fig.savefig(folder / "where.png", dpi=110)
    plt.close(fig)


def draw_static(folder, curves, rep):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    scale = {"leakage": (1 / GPM, "GPM"), "flow_gain": (1 / GPM, "GPM"),
             "pressure_gain": (1 / PSI, "psi")}
    fig, axes = plt.subplots(2, 3, figsize=(15, 8))
    for j, (name, c) in enumerate(curves.items()):
        f, u = scale[name]
        ch = c.channel(1.0)
        b = np.asarray(ch.predict(rep["models"]["baseline"]))
        a = np.asarray(ch.predict(rep["models"]["final"]))
        step = max(1, c.x.size // 4000)
        for ax, zoom in ((axes[0, j], None), (axes[1, j], 2.5e-3)):
            sel = slice(None, None, step)
            if zoom is not None:
                keep = np.abs(c.x) < zoom
                xs, ys, bs, as_ = c.x[keep], c.y[keep], b[keep], a[keep]
            else:
                xs, ys, bs, as_ = c.x[sel], c.y[sel], b[sel], a[sel]
            ax.plot(1e3 * xs, f * ys, ".", ms=1, color="0.6", label="measured")
            ax.plot(1e3 * xs, f * bs, ".", ms=1, label="baseline (Ch. 4)")
            ax.plot(1e3 * xs, f * as_, ".", ms=1,
                    label="augmented: " + ", ".join(rep["effects"]))
            ax.set_xlabel("current [mA]")
            ax.set_ylabel(f"{name} [{u}]")
        axes[0, j].legend(fontsize=7, markerscale=8)
    fig.tight_layout()
    fig.savefig(folder / "bench_diagnosis.png", dpi=110)
    plt.close(fig)
    _draw_where(folder, rep)
