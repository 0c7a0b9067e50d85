"""Sweep configuration files: TOML → validated, SI-unit
:class:`~hydrajax.workflows.sweep.SweepSpec` (pydantic for structure, pint for units)."""

from .loader import (
    ConfigError as ConfigError,
    LoadedConfig as LoadedConfig,
    axis_value as axis_value,
    load_config as load_config,
)
