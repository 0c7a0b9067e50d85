"""Study-specific analyses run after a sweep: extra ``summary.json`` keys and figures.

A configuration names them in ``[summary] analyses = ["ch3_accuracy"]``; each
entry is a function of the labelled dataset returning a dict merged into
``summary.json`` (numbers from :mod:`hydrajax.workflows.accuracy`) and a
function drawing its figures. Names are checked before the sweep runs.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path


def _ch3_accuracy_summary(ds) -> dict:
    from ..workflows.accuracy import ch3_summary

    return ch3_summary(ds)


def _ch3_accuracy_figures(ds, out_dir: Path) -> list[Path]:
    from . import ch3_figures as f

    # 75 Hz on the reference set (thesis Figs. 3.3, 3.5).
    fh = float(ds["natural_frequency"].isel(lap=0, f_over_fh=0).sel(set=str(ds["set"].values[0])))
    paths = f.typical_response(ds, out_dir, f_over_fh=75.0 / fh, stem="fig3_3_3_5_typical_response_75Hz")
    paths += f.errors_vs_frequency(ds, out_dir, stem="fig3_4_3_6_errors")
    paths += f.flow_vs_spool(out_dir, stem="fig2_8_2_9_flow_vs_spool")
    return paths


def _ch3_chart_summary(ds) -> dict:
    from ..workflows.accuracy import chart_summary

    return chart_summary(ds)


def _ch3_chart_figures(ds, out_dir: Path) -> list[Path]:
    from .ch3_figures import chart_contours

    return chart_contours(ds, out_dir)


#: (dataset model name, controller name) of the Chapter 5 configs
_CH5_MODELS = (("sp", "singular_perturbation"), ("fl", "feedback_linearising"), ("pid", "pid"))


def _ch5_robustness_summary(ds) -> dict:
    """Section 5.5 headline numbers of a Chapter 5 β sweep.

    From the dataset: each controller's stability verdict per β (kernel status
    and the growth rate of the error envelope, :func:`tracking.verdict`) and
    robust range (stable and max error < 2 % of the sine amplitude). By extra
    solves of the singular-perturbation loop at the configuration's trajectory:
    the marginal β by bisection between the grid points that bracket it, and
    the errors at β_nom exactly; the Routh–Hurwitz boundary in closed form.
    The extra solves use the parameter set of :mod:`hydrajax.workflows.ch5`."""
    import jax.numpy as jnp
    import numpy as np

    from ..workflows import ch5, tracking

    spec = json.loads(ds.attrs["hydrajax_spec"])
    trajectory = "spline" if spec["parameters"].get("reference.large_displacement") else "sine"
    ratios = np.asarray(ds["beta_ratio"].values)
    out = {"trajectory": trajectory, "robust_range_by_controller": {}}
    verdicts = {}
    for model, controller in _CH5_MODELS:
        if f"max_error_{model}" not in ds:
            continue
        verdicts[model] = np.asarray(tracking.verdict(ds[f"status_{model}"].values,
                                                      ds[f"growth_{model}"].values))
        out["robust_range_by_controller"][controller] = tracking.robust_range(
            ratios, verdicts[model], ds[f"max_error_{model}"].values, ch5.ERROR_BOUND)
    kp0, kv0 = ch5.gains()
    p = spec["parameters"]
    kp = p.get("controller.position_gain", kp0)
    kv = p.get("controller.velocity_gain", kv0)
    force_gain = p.get("controller.force_gain", ch5.FORCE_GAIN)
    _, beta_star = tracking.routh_hurwitz_boundary(ch5.MASS, ch5.DAMPING, ch5.STIFFNESS,
                                                   kp, kv, force_gain)
    out["beta_marginal_ratio_analytic"] = float(beta_star) / ch5.NOMINAL_BULK_MODULUS
    if "sp" not in verdicts:
        return out
    if not np.allclose([kp, kv, force_gain], [kp0, kv0, ch5.FORCE_GAIN], rtol=1e-12):
        out["note"] = ("controller gains differ from the Section 5.5 set: the bisection and "
                       "the β_nom errors (extra solves at that set) are not computed")
        out["robust_range"] = out["robust_range_by_controller"]["singular_perturbation"]
        return out
    out["robust_range"] = out["robust_range_by_controller"]["singular_perturbation"]
    run = ch5.runner(trajectory, "singular_perturbation", ch5.SETTINGS)
    nominal = run(jnp.asarray(ch5.NOMINAL_BULK_MODULUS))
    out["max_error_nominal"] = float(nominal["max_error"])
    out["ss_error_nominal"] = float(nominal["ss_error"])
    stable = verdicts["sp"] == tracking.Verdict.STABLE
    unstable = np.where(~stable)[0]
    if unstable.size and unstable[-1] + 1 < ratios.size and stable[unstable[-1] + 1]:
        lo, hi = ratios[unstable[-1]], ratios[unstable[-1] + 1]
        b, bracket, _ = tracking.bisect_marginal(run, lo * ch5.NOMINAL_BULK_MODULUS,
                                                 hi * ch5.NOMINAL_BULK_MODULUS, 1e-3)
        out["beta_marginal_ratio"] = b / ch5.NOMINAL_BULK_MODULUS
        out["beta_marginal_bracket_ratio"] = [x / ch5.NOMINAL_BULK_MODULUS for x in bracket]
    else:
        out["beta_marginal_ratio"] = None  # no unstable-to-stable crossing on the grid
    return out


def _no_figures(ds, out_dir: Path) -> list[Path]:
    return []


#: name -> (summary function, figures function)
ANALYSES: dict[str, tuple[Callable, Callable]] = {
    "ch3_accuracy": (_ch3_accuracy_summary, _ch3_accuracy_figures),
    "ch3_chart": (_ch3_chart_summary, _ch3_chart_figures),
    "ch5_robustness": (_ch5_robustness_summary, _no_figures),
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
