"""Readers and writers of data files (bench exports, fitted-model files)."""

from .bench_curves import (
    BenchCurve as BenchCurve,
    BenchFormatError as BenchFormatError,
    is_bench_file as is_bench_file,
    parse_number as parse_number,
    read_bench_curve as read_bench_curve,
)
