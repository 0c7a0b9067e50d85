"""Find the missing effect: locate where model and measurement disagree, name the
effect, add it and show the gap shrink. See ``docs/diagnosis.md``.

Importing the package registers the two model-file formats of ``hydrajax
diagnose`` (:mod:`.model_files`) with :mod:`hydrajax.io.model_files`."""

from . import model_files as model_files
from .data import (
    read_rig as read_rig,
    read_time_series as read_time_series,
    write_time_series as write_time_series,
)
from .effects import STATIC_EFFECTS as STATIC_EFFECTS, SYSTEM_EFFECTS as SYSTEM_EFFECTS
from .generator import generate as generate, generate_seeds as generate_seeds
from .rig import Rig as Rig
from .static import diagnose_bench_folder as diagnose_bench_folder
from .time_series import (
    diagnose_record_file as diagnose_record_file,
    diagnose_time_series as diagnose_time_series,
)
from .records import TimeSeries as TimeSeries
from .workflow import diagnose as diagnose
