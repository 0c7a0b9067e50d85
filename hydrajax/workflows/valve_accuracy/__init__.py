"""How accurate is the simplified valve model? (thesis Chapter 3, Sections 3.4–3.5)

* :mod:`.models` — the sweep builders ``ch3_full`` and ``ch3_simplified`` this study
  registers with the sweep engine (the open-loop valve–cylinder family with the
  study's options);
* :mod:`.analysis` — the numbers read from a finished sweep: the invariance of the
  error over the Table 3.1 sets, the errors at f_h/3, where e_∞ crosses a bound
  (:func:`accuracy_summary`), and the a-priori accuracy chart
  (:class:`AccuracyChart`, :func:`query_chart`, :func:`chart_summary`);
  ``accuracy_summary`` and ``chart_summary`` are the sweep analyses ``ch3_accuracy``
  and ``ch3_chart`` this study registers with the engine.

See ``docs/ch3_accuracy.md``.
"""

from . import analysis as analysis, models as models  # register ch3_* builders and analyses
from .analysis import (
    PERIODICITY_WARNING as PERIODICITY_WARNING,
    THESIS_BOUND as THESIS_BOUND,
    THESIS_RATIO as THESIS_RATIO,
    AccuracyChart as AccuracyChart,
    ChartQueryError as ChartQueryError,
    accuracy_summary as accuracy_summary,
    chart_summary as chart_summary,
    crossing as crossing,
    deviation_from_reference_set as deviation_from_reference_set,
    interpolate_log as interpolate_log,
    load_chart as load_chart,
    invariance_spread as invariance_spread,
    query_chart as query_chart,
)
