"""The ``ch5_robustness`` sweep analysis: the Section 5.5 headline numbers of a
``hydrajax run sweeps/ch5_*.toml`` dataset, by :func:`.study.robustness_summary` on the
dataset's metric arrays (the computation :func:`.study.robustness_study` applies to its
own sweeps)."""

from __future__ import annotations

import json

import numpy as np

from ..sweep.analyses import register_analysis
from .loop import FORCE_GAIN, gains
from .study import robustness_summary

#: (dataset model name, controller) of the Chapter 5 configs. Per model the analysis
#: reads the metrics ``status_<model>``, ``growth_<model>``, ``max_error_<model>``,
#: ``ss_error_<model>`` and, if present, ``saturation_<model>``.
DATASET_MODELS = (("sp", "singular_perturbation"), ("fl", "feedback_linearising"),
                  ("pid", "pid"))


def sweep_parameters(ds) -> dict:
    """The base parameter values [SI] of the sweep that made ``ds``, by path."""
    return json.loads(ds.attrs["hydrajax_spec"])["parameters"]


def trajectory_of(ds) -> str:
    """``"sine"`` or ``"spline"``: the reference of the sweep that made ``ds``."""
    return "spline" if sweep_parameters(ds).get("reference.large_displacement") else "sine"


def dataset_results(ds) -> dict:
    """{controller: arrays over the metric window} of the models of :data:`DATASET_MODELS`
    present in ``ds`` (``saturation_fraction`` None where not measured)."""
    results = {}
    for model, controller in DATASET_MODELS:
        if f"max_error_{model}" not in ds:
            continue
        results[controller] = {
            "status": ds[f"status_{model}"].values,
            "growth_rate": ds[f"growth_{model}"].values,
            "max_error": ds[f"max_error_{model}"].values,
            "ss_error": ds[f"ss_error_{model}"].values,
            "saturation_fraction": (ds[f"saturation_{model}"].values
                                    if f"saturation_{model}" in ds else None)}
    return results


@register_analysis("ch5_robustness")
def robustness_analysis(ds) -> dict:
    """:func:`.study.robustness_summary` of a Chapter 5 β sweep dataset, with the
    sweep's gains (k_p, k_v, K) and trajectory."""
    p = sweep_parameters(ds)
    kp, kv = gains()
    controller_gains = (p.get("controller.position_gain", kp), p.get("controller.velocity_gain", kv),
                        p.get("controller.force_gain", FORCE_GAIN))
    return robustness_summary(np.asarray(ds["beta_ratio"].values), dataset_results(ds),
                              trajectory_of(ds), controller_gains)
