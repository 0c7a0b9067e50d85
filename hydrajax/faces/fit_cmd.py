"""``hydrajax fit CONFIG --out DIR``: fit a model to data as a TOML configuration says.

``fit`` reads a fit configuration (TOML, e.g. ``sweeps/fit_servovalve_bench.toml``),
the bench curves it names, fits the Chapter 4 leakage model to all curves
together and writes ``DIR/model.toml`` (parameters, uncertainties, misfit,
closed-form estimate, data provenance), ``DIR/summary.json`` and figures.
A configuration with ``kind = "actuator"`` (e.g. ``sweeps/fit_actuator.toml``)
fits the grey-box actuator model to a sampled record instead: ``DIR/model.toml``
(every parameter, standard errors, effects, windows, rms errors, data
provenance), ``DIR/summary.json`` (the whole study) and
``DIR/figures/actuator_fit``. A configuration with ``kind = "circuit"`` (e.g.
``sweeps/fit_supply_circuit.toml``) fits named values of a circuit file to
measured states and outputs: ``DIR/model.toml`` (each value with its standard
error, the misfit per channel), ``DIR/summary.json`` and
``DIR/figures/circuit_fit``. Relative data paths are resolved against the
current directory; ``--data`` overrides ``[data] folder`` (or ``[data] file``).
``hydrajax predict DIR/model.toml`` evaluates the model on new inputs. Exit
codes: 0 done (also when the fit did not converge: the model file says so), 2
invalid configuration or data.
"""

from __future__ import annotations

import sys
from pathlib import Path


from .._checks import ParameterError
from ..io.errors import DataError
from ..io.json_files import write_json
from ..io.schema import ConfigError, read_toml
from ..units import unit_suffix
from ..workflows import actuator
from ..workflows.fitting import circuit_record, servovalve_bench
from .config.circuit_fit import load_circuit_fit, write_circuit_model
from .figures.actuator import actuator_fit_figure
from .figures.circuit_fit import circuit_fit_figure
from .figures.fitting import bench_fit_figures


def register(subparsers) -> None:
    p = subparsers.add_parser("fit", help="fit a model to data (TOML configuration)",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("config", type=Path, help="fit configuration (e.g. sweeps/fit_servovalve_bench.toml)")
    p.add_argument("--out", type=Path, required=True, help="output folder (model.toml goes here)")
    p.add_argument("--data", type=Path, default=None,
                   help="data folder or file (overrides [data] folder or [data] file)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.set_defaults(func=run_fit)


def run_fit(args) -> int:
    try:
        raw = read_toml(args.config)
        if actuator.is_actuator_config(raw):
            config = actuator.load_config(args.config, args.data)
            fitted = actuator.fit_record(config, progress=lambda m: print(m, file=sys.stderr))
            report = _actuator_report
        elif raw.get("kind") == circuit_record.KIND:
            config = load_circuit_fit(args.config, args.data)
            try:
                fitted = (config, circuit_record.fit_circuit_record(
                    config.netlist, config.record, config.parameters, config.solver,
                    config.fit))
            except ParameterError as e:
                raise ConfigError("\n".join(f"{args.config}: {line}"
                                            for line in str(e).splitlines())) from None
            report = _circuit_report
        elif "kind" in raw:
            raise ConfigError(f"{args.config}: kind: expected {actuator.KIND!r} or "
                              f"{circuit_record.KIND!r}, or no kind for a servovalve bench "
                              f"fit (got {raw['kind']!r})")
        else:
            config = servovalve_bench.load_config(args.config, args.data)
            fitted = servovalve_bench.fit_servovalve_bench(config)
            report = _bench_report
    except (ConfigError, DataError, ParameterError) as e:
        print(f"hydrajax fit: {e}", file=sys.stderr)
        return 2
    report(fitted, Path(args.out), figures=not args.no_figures)
    return 0


def _bench_report(bench, out: Path, figures: bool) -> None:
    servovalve_bench.write_model_file(out / "model.toml", bench)
    write_json(out / "summary.json", bench.as_dict())
    if figures:
        bench_fit_figures(out / "figures", bench)
    print(bench.result.summary())
    cf, result = bench.closed_form, bench.result
    if cf is not None:
        unit = dict(zip(result.names, result.units))
        curve_unit = dict(zip(result.channel_names, result.channel_units))
        print(f"closed form (4.13, 4.14, 4.16): K = {float(cf.flow_gain):.6g}{unit_suffix(unit['K'])}, "
              f"x0 = {float(cf.null_opening):.6g}{unit_suffix(unit['x0'])}, "
              f"k = {float(cf.leakage_gain):.6g}{unit_suffix(unit['k'])}; rms misfit "
              + ", ".join(f"{n}: {v:.4g}{unit_suffix(curve_unit[n])}"
                          for n, v in bench.closed_form_rms.items()))
    else:
        print(f"closed form (4.13, 4.14, 4.16) not available: {bench.closed_form_error}")
    print(f"wrote {out / 'model.toml'}")


def _actuator_report(fitted, out: Path, figures: bool) -> None:
    actuator.write_model_file(out / "model.toml", fitted)
    write_json(out / "summary.json", fitted.as_dict())
    if figures:
        actuator_fit_figure(out / "figures", fitted)
    study = fitted.study
    print(study.final.summary())
    print("effects added: " + (", ".join(study.effects) or "none"))
    print("free-simulation rms error [output unit]:")
    for w in ("fit", "test"):
        print(f"  {w:>4s} window: " + ", ".join(f"{k} {v:.4f}" for k, v in study.rms[w].items()))
    print(f"wrote {out / 'model.toml'}")


def _circuit_report(fitted, out: Path, figures: bool) -> None:
    config, fit = fitted
    summary = write_circuit_model(out / "model.toml", config, fit)
    write_json(out / "summary.json", summary)
    if figures:
        circuit_fit_figure(out / "figures", config, fit)
    print(fit.result.summary())
    print("  rms misfit at the start: " + ", ".join(
        f"{name} {values['rms_at_start']:.4g}{unit_suffix(values['unit'])}"
        for name, values in sorted(summary["channels"].items())))
    if fit.status.name != "SUCCESS":
        print(f"warning: the fitted circuit's simulation over the record stopped: "
              f"{fit.status.name}", file=sys.stderr)
    print(f"wrote {out / 'model.toml'}")
