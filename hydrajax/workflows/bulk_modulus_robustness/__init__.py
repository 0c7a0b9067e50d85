"""Robustness of the tracking controller to the bulk modulus (thesis Chapter 5).

* :mod:`.loop` — the Section 5.5 plant, gains, references and controllers, and
  :func:`system`, the closed loop at a given β;
* :mod:`.tracking` — errors, the stability verdict and the β bisection over the
  metric window;
* :mod:`.study` — the robustness study (:func:`robustness_study`), the one
  computation of its headline numbers (:func:`robustness_summary`) and the one
  definition of a robust β (:func:`sweep_summary`);
* :mod:`.models`, :mod:`.metrics`, :mod:`.analysis` — the sweep builders (``ch5_*``),
  metric kinds (``last_period_max_abs``, ``growth_per_period``) and the analysis
  ``ch5_robustness`` this study registers with the sweep engine.

See ``docs/controller.md``.
"""

# register the builders, metric kinds and the analysis with the sweep engine
from . import analysis as analysis, metrics as metrics, models as models, tracking as tracking
from .loop import (
    AREA as AREA,
    COMMAND_LIMIT as COMMAND_LIMIT,
    DAMPING as DAMPING,
    DAMPING_RATIO as DAMPING_RATIO,
    FLOW_COEFFICIENT as FLOW_COEFFICIENT,
    FORCE_GAIN as FORCE_GAIN,
    LEAKAGE as LEAKAGE,
    LINE_VOLUME as LINE_VOLUME,
    MASS as MASS,
    NATURAL_FREQUENCY as NATURAL_FREQUENCY,
    NOMINAL_BULK_MODULUS as NOMINAL_BULK_MODULUS,
    RETURN_PRESSURE as RETURN_PRESSURE,
    SETTINGS as SETTINGS,
    SINE_AMPLITUDE as SINE_AMPLITUDE,
    SINE_FREQUENCY as SINE_FREQUENCY,
    SPLINE_KNOTS as SPLINE_KNOTS,
    SPLINE_PERIOD as SPLINE_PERIOD,
    SPOOL_STROKE as SPOOL_STROKE,
    STIFFNESS as STIFFNESS,
    STROKE as STROKE,
    SUPPLY_PRESSURE as SUPPLY_PRESSURE,
    VOLUME as VOLUME,
    components as components,
    controller_for as controller_for,
    feedback_linearising_controller as feedback_linearising_controller,
    gains as gains,
    initial_state as initial_state,
    nominal_plant as nominal_plant,
    pid_controller as pid_controller,
    pid_gains as pid_gains,
    reference as reference,
    sine_reference as sine_reference,
    singular_perturbation_controller as singular_perturbation_controller,
    spline_reference as spline_reference,
    system as system,
)
from .study import (
    ERROR_BOUND as ERROR_BOUND,
    GRIDS as GRIDS,
    ROBUST_DEFINITION as ROBUST_DEFINITION,
    drifting_beta_run as drifting_beta_run,
    drifting_bulk_modulus as drifting_bulk_modulus,
    feasibility_margins as feasibility_margins,
    leakage_study as leakage_study,
    marginal_bracket as marginal_bracket,
    marginal_ratio as marginal_ratio,
    max_error_of_gains as max_error_of_gains,
    robustness_study as robustness_study,
    robustness_summary as robustness_summary,
    runner as runner,
    saturation_report as saturation_report,
    sweep_summary as sweep_summary,
)
