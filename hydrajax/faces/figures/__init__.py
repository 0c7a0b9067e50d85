"""Figures: sweep figures (:mod:`.sweep`) and the figures of each study."""

from ._plot import pyplot as pyplot, save as save
from .sweep import make_figures as make_figures
