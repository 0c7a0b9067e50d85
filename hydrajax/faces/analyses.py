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


#: name -> (summary function, figures function)
ANALYSES: dict[str, tuple[Callable, Callable]] = {
    "ch3_accuracy": (_ch3_accuracy_summary, _ch3_accuracy_figures),
    "ch3_chart": (_ch3_chart_summary, _ch3_chart_figures),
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
