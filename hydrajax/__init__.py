"""hydrajax: simulation, sweeps, fitting and diagnosis of electro-hydraulic servo systems.

Physics from B. Eryilmaz, *Improved Nonlinear Modeling and Control of
Electro-Hydraulic Systems*. Everything runs in float64: importing the package
enables ``jax_enable_x64``.

Layers, each importing only those before it:

* :mod:`.components` — valves, cylinder, loads, controllers, input signals and
  circuit elements: equations over parameter pytrees, one per file;
* :mod:`.systems` — components assembled into right-hand sides (any circuit,
  :class:`Circuit`), and the linear theory;
* :mod:`.kernel` — :func:`simulate`: diffrax, tolerances, statuses, batches;
* :mod:`.workflows` — sweeps, fitting, the effect search, diagnosis and the studies;
* :mod:`.faces` — the ``hydrajax`` command line and the figures.

Leaves any layer may use: :mod:`.io` (files), :mod:`.units` (pint), ``_checks``
(parameter checks) and ``_registry`` (named registries).

Equinox's runtime checks (which diffrax puts on save times and the first step)
return NaN instead of calling back to Python: importing the package sets
``EQX_ON_ERROR=nan`` unless the environment already sets it or equinox is
already imported. A failed check then ends as a ``non_finite`` status, and the
compiled programs have no host callbacks, so they can be stored
(:mod:`hydrajax.kernel.program_cache`).
"""

import os as _os
import sys as _sys

if "equinox" not in _sys.modules:
    _os.environ.setdefault("EQX_ON_ERROR", "nan")

import jax as _jax  # noqa: E402

_jax.config.update("jax_enable_x64", True)

from ._checks import ParameterError as ParameterError
from .components import (
    Constant as Constant,
    CubicSplineSignal as CubicSplineSignal,
    DoubleActingCylinder as DoubleActingCylinder,
    LeakyServovalve as LeakyServovalve,
    MassSpringDamper as MassSpringDamper,
    FeedbackLinearisingController as FeedbackLinearisingController,
    NominalPlant as NominalPlant,
    OpenLoop as OpenLoop,
    SingularPerturbationController as SingularPerturbationController,
    PiecewiseLinearValve as PiecewiseLinearValve,
    Sine as Sine,
    Supply as Supply,
    UnifiedProportionalValve as UnifiedProportionalValve,
    saturation as saturation,
)
from .kernel import (
    SimulationResult as SimulationResult,
    SolverSettings as SolverSettings,
    Status as Status,
    simulate as simulate,
    simulate_batch as simulate_batch,
    stack as stack,
)
from .systems import (
    Circuit as Circuit,
    IncompressibleSystem as IncompressibleSystem,
    ValveCylinderSystem as ValveCylinderSystem,
    VaryingBulkModulusSystem as VaryingBulkModulusSystem,
    hydraulic_damping_ratio as hydraulic_damping_ratio,
    hydraulic_natural_frequency as hydraulic_natural_frequency,
)

__version__ = "0.1.0"
