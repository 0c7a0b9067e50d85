"""Plan the test before it runs: the excitation that makes candidate effects visible and
told apart in the record the diagnosis will fit. See ``docs/design.md``.

* :mod:`.criterion` — the Schur-complement Fisher information of any
  simulate-and-observe function, the D-optimal criterion, the optimiser;
* :mod:`.excitation` — the multisine parametrisation (amplitudes ≥ 0, phases);
* :mod:`.limits` — spool, command rate, stroke and pressure limits: penalties and checks;
* :mod:`.rig_design` — :func:`design_excitation` for a diagnosis rig.
"""

from .criterion import (
    d_criterion as d_criterion,
    information as information,
    objective as objective,
    optimise as optimise,
    schur_information as schur_information,
)
from .excitation import MultisineGrid as MultisineGrid, frequency_grid as frequency_grid
from .limits import Limits as Limits
from .rig_design import (
    Assessment as Assessment,
    Design as Design,
    design_excitation as design_excitation,
    rig_observer as rig_observer,
)
