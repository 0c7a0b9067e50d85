"""Find the effect a calibrated model is missing: score tests, refits, BIC, held-out rows.

One engine for every "which augmentation does the data ask for" question
(the diagnosis of rigs and bench curves, the actuator study), on top of
:mod:`hydrajax.workflows.fitting`. See ``docs/diagnosis.md``.

* :class:`Effect`, :class:`EffectParameter` — a candidate: parameters with an
  exact off value, bounds, scale, unit and refit start;
* :func:`score_tests` — the Lagrange-multiplier statistic of every candidate at
  strength 0 (one forward-mode Jacobian);
* :func:`refit_with`, :func:`refit_each` — refits (a caller may pass its own strategy);
* :func:`evaluate`, :func:`bic` — training/held-out misfit and the criterion
  (noise known or estimated);
* :func:`search`, :class:`SearchOptions` — the loop and its options;
* :func:`huber_channels` — outlying residuals down-weighted (Huber) as larger σ.
"""

from .effects import Effect as Effect, EffectParameter as EffectParameter
from .evaluation import (
    Evaluation as Evaluation,
    bic as bic,
    evaluate as evaluate,
    predictions as predictions,
)
from .refit import (
    START_MARGIN as START_MARGIN,
    Refit as Refit,
    best_of as best_of,
    fit_free as fit_free,
    refit_each as refit_each,
    refit_with as refit_with,
    strictly_inside as strictly_inside,
)
from .robust import RobustWeights as RobustWeights, huber_channels as huber_channels
from .score import (
    SCORE_LEVEL as SCORE_LEVEL,
    chi2_sf as chi2_sf,
    effect_columns as effect_columns,
    free_parameters as free_parameters,
    full_parameters as full_parameters,
    score_tests as score_tests,
)
from .search import (
    CandidateRefit as CandidateRefit,
    Round as Round,
    SearchOptions as SearchOptions,
    SearchResult as SearchResult,
    at_noise_floor as at_noise_floor,
    noise_floor_chi2 as noise_floor_chi2,
    search as search,
)
