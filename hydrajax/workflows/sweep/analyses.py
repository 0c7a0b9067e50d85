"""Study analyses of a finished sweep: named functions of the labelled dataset that
return extra ``summary.json`` entries.

A study registers its analyses from its own package (the engine imports no study)::

    @register_analysis("ch5_robustness")
    def robustness_analysis(ds) -> dict: ...

A sweep names them in :attr:`~hydrajax.workflows.sweep.SweepSpec.analyses`
(``[summary] analyses = [...]`` in a configuration); :func:`~hydrajax.workflows.sweep.run_sweep`
applies them, in that order, to the assembled dataset and writes their entries into
``summary.json`` with the engine's own.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from ..._registry import Registry

#: The analyses by name: dataset -> dict of summary entries (JSON-ready).
ANALYSES: Registry[Callable[[object], dict]] = Registry("analysis")
#: Decorator: register a function ``dataset -> dict`` under a name.
register_analysis = ANALYSES.register
get_analysis = ANALYSES.__getitem__
analysis_names = ANALYSES.names


def apply_analyses(names: Iterable[str], dataset, summary: dict) -> dict:
    """``summary`` with the entries of the named analyses of ``dataset`` merged in,
    in the order named (a later analysis overrides an earlier one's equal key)."""
    out = dict(summary)
    for name in names:
        out.update(ANALYSES[name](dataset))
    return out
