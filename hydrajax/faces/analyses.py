"""Study-specific analyses run after a sweep: extra ``summary.json`` keys and figures.

A configuration names them in ``[summary] analyses = ["ch3_accuracy"]``; each
entry is a function of the labelled dataset returning a dict merged into
``summary.json`` (numbers from :mod:`hydrajax.workflows.valve_accuracy`) and a
function drawing its figures. Names are checked before the sweep runs.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path


def _ch3_accuracy_summary(ds) -> dict:
    from ..workflows.valve_accuracy import accuracy_summary

    return accuracy_summary(ds)


def _ch3_accuracy_figures(ds, out_dir: Path) -> list[Path]:
    from .figures import valve_accuracy as f

    # 75 Hz on the reference set (thesis Figs. 3.3, 3.5).
    fh = float(ds["natural_frequency"].isel(lap=0, f_over_fh=0).sel(set=str(ds["set"].values[0])))
    paths = f.typical_response(ds, out_dir, f_over_fh=75.0 / fh, stem="fig3_3_3_5_typical_response_75Hz")
    paths += f.errors_vs_frequency(ds, out_dir, stem="fig3_4_3_6_errors")
    paths += f.flow_vs_spool(out_dir, stem="fig2_8_2_9_flow_vs_spool")
    return paths


def _ch3_chart_summary(ds) -> dict:
    from ..workflows.valve_accuracy import chart_summary

    return chart_summary(ds)


def _ch3_chart_figures(ds, out_dir: Path) -> list[Path]:
    from .figures.valve_accuracy import chart_contours

    return chart_contours(ds, out_dir)


#: (dataset model name, controller name) of the Chapter 5 configs
_CH5_MODELS = (("sp", "singular_perturbation"), ("fl", "feedback_linearising"), ("pid", "pid"))


def _ch5_trajectory(spec) -> str:
    return "spline" if spec["parameters"].get("reference.large_displacement") else "sine"


def _ch5_results(ds) -> dict:
    """{controller: arrays over the metric window} from a Chapter 5 dataset."""
    import numpy as np

    results = {}
    for model, controller in _CH5_MODELS:
        if f"max_error_{model}" not in ds:
            continue
        sat = (ds[f"saturation_{model}"].values if f"saturation_{model}" in ds
               else np.zeros(ds[f"max_error_{model}"].shape))
        results[controller] = {"status": ds[f"status_{model}"].values,
                               "growth_rate": ds[f"growth_{model}"].values,
                               "max_error": ds[f"max_error_{model}"].values,
                               "ss_error": ds[f"ss_error_{model}"].values,
                               "saturation_fraction": sat}
    return results


def _ch5_robustness_summary(ds) -> dict:
    """Section 5.5 headline numbers of a Chapter 5 β sweep.

    From the dataset (metrics over the metric window): each controller's stability
    verdict per β, robust range and spool saturation, by
    :func:`hydrajax.workflows.bulk_modulus_robustness.sweep_summary` — the same definition as
    ``ch5.robustness_study``; the errors at the grid point nearest β_nom. On the
    sine, by extra solves of the singular-perturbation loop: the marginal β by
    bisection between the grid points that bracket it, and the errors at β_nom
    exactly. The Routh–Hurwitz boundary in closed form. The extra solves use the
    parameter set of :mod:`hydrajax.workflows.bulk_modulus_robustness`."""
    import jax.numpy as jnp
    import numpy as np

    from ..systems.linear import routh_hurwitz_boundary
    from ..workflows import bulk_modulus_robustness as ch5

    spec = json.loads(ds.attrs["hydrajax_spec"])
    trajectory = _ch5_trajectory(spec)
    ratios = np.asarray(ds["beta_ratio"].values)
    results = _ch5_results(ds)
    s = ch5.sweep_summary(ratios, results)
    missing = [m for m, c in _CH5_MODELS if c in results and f"saturation_{m}" not in ds]
    out = {"trajectory": trajectory,
           "robust_definition": (f"stable (no divergence, growth < 0, spool inside ±L over the "
                                 f"window) and max error over the window <= "
                                 f"{ch5.ERROR_BOUND:g} m"),
           "robust_range_by_controller": s["robust_range_by_controller"],
           "saturation": s["saturation"]}
    if missing:
        out["note_saturation"] = ("no saturation_<model> metric for " + ", ".join(missing)
                                  + ": their verdicts ignore spool saturation")
    i_nom = int(np.argmin(np.abs(np.log(ratios))))
    out["errors_near_nominal"] = {
        "beta_ratio": float(ratios[i_nom]),
        **{c: {"max_error": float(r["max_error"][i_nom]), "ss_error": float(r["ss_error"][i_nom])}
           for c, r in results.items()}}
    kp0, kv0 = ch5.gains()
    p = spec["parameters"]
    kp = p.get("controller.position_gain", kp0)
    kv = p.get("controller.velocity_gain", kv0)
    force_gain = p.get("controller.force_gain", ch5.FORCE_GAIN)
    _, beta_star = routh_hurwitz_boundary(ch5.MASS, ch5.DAMPING, ch5.STIFFNESS,
                                                   kp, kv, force_gain)
    out["beta_marginal_ratio_analytic"] = float(beta_star) / ch5.NOMINAL_BULK_MODULUS
    if "singular_perturbation" not in results:
        return out
    out["robust_range"] = s["robust_range_by_controller"]["singular_perturbation"]
    bracket = ch5.marginal_bracket(ratios, s["verdicts"]["singular_perturbation"])
    out["beta_marginal_grid_bracket_ratio"] = None if bracket is None else list(bracket)
    if not np.allclose([kp, kv, force_gain], [kp0, kv0, ch5.FORCE_GAIN], rtol=1e-12):
        out["note"] = ("controller gains differ from the Section 5.5 set: the bisection and "
                       "the β_nom errors (extra solves at that set) are not computed")
        return out
    if trajectory != "sine":
        out["note"] = ("the bisection and the exact β_nom errors are computed on the sine "
                       "(sweeps/ch5_bulk_modulus.toml); here: the grid bracket and the "
                       "nearest grid point")
        return out
    run = ch5.runner(trajectory, "singular_perturbation", ch5.SETTINGS)
    nominal = run(jnp.asarray(ch5.NOMINAL_BULK_MODULUS))
    out["max_error_nominal"] = float(nominal["max_error"])
    out["ss_error_nominal"] = float(nominal["ss_error"])
    if bracket is None:
        out["beta_marginal_ratio"] = None  # no unstable-to-stable crossing on the grid
    else:
        out.update(ch5.marginal_ratio(run, bracket, 1e-3))
    return out


def _ch5_robustness_figures(ds, out_dir: Path) -> list[Path]:
    """Trajectory and tracking error over the last period at the grid point nearest
    β_nom, each controller (cf. thesis Figs. 5.3, 5.5); needs the traces
    ``reference`` and ``tracking_error``."""
    import numpy as np

    from .figures import pyplot as _pyplot, save as _save

    models = [(m, c) for m, c in _CH5_MODELS if f"tracking_error_{m}" in ds
              and f"reference_{m}" in ds]
    if not models:
        return []
    ratios = np.asarray(ds["beta_ratio"].values)
    i = int(np.argmin(np.abs(np.log(ratios))))
    sub = ds.isel(beta=i)
    plt = _pyplot()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6.4, 6.0), sharex=True)
    phase = sub["phase"].values
    xd = sub[f"reference_{models[0][0]}"].values
    ax1.plot(phase, xd, "k-", lw=2.5, alpha=0.35, label="x_d (reference)")
    for m, c in models:
        e = sub[f"tracking_error_{m}"].values
        ax1.plot(phase, xd + e, "--", label=f"x_p, {c}")
        ax2.plot(phase, e, label=c)
    ax1.set_ylabel("position [m]")
    ax2.set_ylabel("tracking error x_p − x_d [m]")
    ax2.set_xlabel("t/T over the last simulated period [1]")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    traj = _ch5_trajectory(json.loads(ds.attrs["hydrajax_spec"]))
    fig_no = "5.3" if traj == "sine" else "5.5"
    ax1.set_title(f"Trajectory and tracking error at β/β_nom = {ratios[i]:.4g}\n"
                  f"(grid point nearest β_nom; cf. thesis Fig. {fig_no})", fontsize=9)
    return _save(fig, plt, out_dir, "trajectory_error_nominal")


#: name -> (summary function, figures function)
ANALYSES: dict[str, tuple[Callable, Callable]] = {
    "ch3_accuracy": (_ch3_accuracy_summary, _ch3_accuracy_figures),
    "ch3_chart": (_ch3_chart_summary, _ch3_chart_figures),
    "ch5_robustness": (_ch5_robustness_summary, _ch5_robustness_figures),
}


def check_names(names, where: str) -> list[str]:
    """Error lines for unknown analysis names (empty when all are known)."""
    return [f"{where}: summary.analyses[{i}]: unknown analysis {n!r}; expected one of: "
            f"{', '.join(sorted(ANALYSES))}" for i, n in enumerate(names) if n not in ANALYSES]


def apply(names, outcome, out_dir: Path, *, figures: bool = True) -> list[Path]:
    """Run the named analyses on a finished sweep; rewrite ``summary.json``."""
    if not names:
        return []
    paths = []
    summary = outcome.summary
    for name in names:
        make_summary, make_figures = ANALYSES[name]
        summary.update(make_summary(outcome.dataset))
        if figures:
            paths += make_figures(outcome.dataset, Path(out_dir) / "figures")
    text = json.dumps(_finite(summary), indent=1, ensure_ascii=False, default=_default)
    (Path(out_dir) / "summary.json").write_text(text + "\n")
    return paths


def _finite(x):
    """NaN and ±inf as null (strict JSON)."""
    import math

    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    return x


def _default(x):
    import numpy as np

    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(type(x))
