"""The sweep engine: grids of scenarios run as compiled, vmapped, sharded
chunks, stored chunk by chunk (resumable) and assembled into a labelled
dataset.

Python API::

    plan = plan_sweep(spec, chunk_size=None, devices=None)   # validate + lay out
    outcome = run_sweep(plan, "results/name")                # dataset + summary

``spec`` is a :class:`SweepSpec` (SI units throughout); the ``hydrajax run``
command builds one from a TOML file. Studies register their model builders
(:mod:`.models`), metric kinds (:mod:`.metrics`) and analyses (:mod:`.analyses`,
extra ``summary.json`` entries) from their own packages.
"""

from . import analyses as analyses, metrics as metrics, models as models
from .analyses import (
    analysis_names as analysis_names,
    apply_analyses as apply_analyses,
    register_analysis as register_analysis,
)
from .engine import (
    SweepOutcome as SweepOutcome,
    SweepPlan as SweepPlan,
    compile_plan as compile_plan,
    plan_sweep as plan_sweep,
    run_sweep as run_sweep,
    versions as versions,
)
from .grid import Grid as Grid, expand as expand
from .scenario import make_scenario_function as make_scenario_function
from .store import OutputFolderBusy as OutputFolderBusy, output_lock as output_lock
from .spec import (
    Axis as Axis,
    MetricSpec as MetricSpec,
    ModelSpec as ModelSpec,
    SensitivitySpec as SensitivitySpec,
    SolverSpec as SolverSpec,
    SweepSpec as SweepSpec,
    SweepSpecError as SweepSpecError,
    TimeGrid as TimeGrid,
)
