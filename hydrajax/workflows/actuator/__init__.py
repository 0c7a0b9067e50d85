"""Grey-box fit of a sampled valve–chamber–load record (scaled units, time in samples).

* :func:`read_actuator_record` — the CSV record (columns ``k``, ``u``, ``p``);
* :data:`EFFECTS` (:data:`DEFAULT_CANDIDATES` the ones a study tries unless
  told), :func:`baseline_parameters`, :func:`build_system` — the model of
  :class:`hydrajax.systems.actuator_benchmark.ActuatorBenchmarkSystem` as a fit
  target;
* :func:`run_study` — ARX reference, baseline fit, effect search
  (:mod:`hydrajax.workflows.effect_search`: score test, refit, BIC,
  confirmation window), final refit and free-simulation errors;
* :func:`load_config`, :func:`fit_record` — the ``kind = "actuator"`` fit
  configuration and the configured study of a record (:mod:`.config`);
* :func:`write_model_file`, :func:`read_model_file`, :func:`predict` — the model
  file ``hydrajax.fitted_actuator.v1`` (:mod:`.model_file`).

See ``docs/fitting.md``.
"""

from .data import (
    ActuatorRecord as ActuatorRecord,
    read_actuator_record as read_actuator_record,
)
from .model import (
    DEFAULT_CANDIDATES as DEFAULT_CANDIDATES,
    EFFECTS as EFFECTS,
    baseline_parameters as baseline_parameters,
    build_system as build_system,
    parameter_values as parameter_values,
    simulate_output as simulate_output,
)
from .study import (
    ActuatorStudy as ActuatorStudy,
    ActuatorStudySettings as ActuatorStudySettings,
    run_study as run_study,
    spectral_peak as spectral_peak,
)
from .config import (
    KIND as KIND,
    ActuatorFit as ActuatorFit,
    ActuatorFitConfig as ActuatorFitConfig,
    is_actuator_config as is_actuator_config,
    fit_record as fit_record,
    load_config as load_config,
)
from .model_file import (
    predict as predict,
    read_model_file as read_model_file,
    write_model_file as write_model_file,
)
