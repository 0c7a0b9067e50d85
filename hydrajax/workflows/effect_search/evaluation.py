"""Misfit of a model on the training and held-out rows, and the information criterion."""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import numpy as np

#: How the noise level enters the BIC (see :func:`bic`).
NOISE_MODES = ("known", "estimated")


@dataclasses.dataclass
class Evaluation:
    """χ² and normalised rms of a model on the training and held-out rows."""

    chi2_train: float
    chi2_heldout: float
    n_train: int
    n_heldout: int
    gap_train: float
    gap_heldout: float
    channel_gap_heldout: dict


def column_names(channel, ndim: int) -> list[str] | None:
    """The column names of a two-dimensional channel whose name lists them separated by
    commas (``"x_p,P_1,P_2"``, with a ``unit``); ``None`` for a channel reported whole."""
    if ndim == 2 and getattr(channel, "unit", "") and "," in channel.name:
        return channel.name.split(",")
    return None


def evaluate(model, channels, masks) -> Evaluation:
    """Noise-normalised misfit: gap = √(mean((prediction − observed)/σ)²) per segment.

    ``masks`` mark each channel's held-out rows (True); the training rows are the
    others of positive weight (a masked sample has weight 0 and is in neither). A gap of 1 is the noise
    floor (residuals as large as the stated noise); with σ = 1 the gaps are rms
    errors in the data's unit. A two-dimensional channel whose name lists its
    columns separated by commas (``"x_p,P_1,P_2"``) is reported per column."""
    channels = tuple(channels)
    chi_t = chi_h = 0.0
    n_t = n_h = 0
    per = {}
    for c, held, prediction in zip(channels, masks, predictions(model, channels)):
        # (prediction − observed)/σ in numpy: no compiled program per channel shape
        z = (np.asarray(prediction) - np.asarray(c.observed)) / np.asarray(c.sigma)
        z = np.where(np.isfinite(z), z, 1e6)
        held = np.broadcast_to(np.asarray(held, bool), z.shape)
        train = ~held & (np.broadcast_to(np.asarray(c.weight), z.shape) > 0)
        chi_t += float(np.sum(z[train] ** 2))
        chi_h += float(np.sum(z[held] ** 2))
        n_t += int(np.sum(train))
        n_h += int(np.sum(held))
        names = column_names(c, z.ndim)
        if names is not None:
            for k, nm in enumerate(names):
                hk = held[:, k]
                per[nm] = float(np.sqrt(np.mean(z[hk, k] ** 2))) if np.any(hk) else float("nan")
        else:
            per[c.name] = float(np.sqrt(np.mean(z[held] ** 2))) if np.any(held) else float("nan")
    return Evaluation(chi_t, chi_h, n_t, n_h, math.sqrt(chi_t / max(n_t, 1)),
                      math.sqrt(chi_h / max(n_h, 1)), per)


@eqx.filter_jit
def predictions(model, channels):
    """Every channel's prediction (a tuple of channels) in one compiled program per
    model structure (run op by op, a segmented record's assembly alone compiled some
    fifty small programs)."""
    return [c.predict(model) for c in channels]


def bic(chi2, n_params, n, noise="known"):
    """Bayesian information criterion of a least-squares fit with ``n_params``
    parameters to ``n`` residuals of sum of squares ``chi2``.

    * ``noise="known"`` (σ is the noise level): χ² + p ln n;
    * ``noise="estimated"`` (σ² estimated as χ²/n): n ln(χ²/n) + p ln n.
    """
    n = max(n, 2)
    if noise == "known":
        return chi2 + n_params * math.log(n)
    if noise == "estimated":
        return n * math.log(chi2 / n) + n_params * math.log(n)
    raise ValueError(f"bic: noise={noise!r}; expected one of {NOISE_MODES}")
