"""Readers and writers of files: test-bench exports (:mod:`.bench_curves`), CSV cells
and tables, JSON, configuration and model files (:mod:`.schema`, :mod:`.model_files`)."""

from .bench_curves import (
    BenchCurve as BenchCurve,
    is_bench_file as is_bench_file,
    parse_number as parse_number,
    read_bench_curve as read_bench_curve,
)
from .errors import DataError as DataError
from .schema import ConfigError as ConfigError
