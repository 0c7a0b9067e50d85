"""Huber down-weighting of outlying residuals, written as per-element noise levels.

    channels, report = huber_channels(model, channels, masks, threshold)  # stated σ in

A logger glitch (a spike, a dropped bit) within the physical range is a
residual of tens of σ that least squares fits at the expense of every other
sample. Huber's M-estimator (Huber 1964; Huber & Ronchetti, *Robust
Statistics*, 2nd ed., §4.5) replaces the square ρ(z) = z² by z² for
|z| ≤ c s and 2 c s |z| − (c s)² beyond, where z is the residual in units of
the stated noise σ and s the residuals' robust scale. Iteratively reweighted
least squares turns this into weights w = min(1, c s/|z|) on z², which this
module writes as a larger noise level σ' = σ/√w of the outlying elements —
so every part of the engine (fits, score tests, BIC, held-out gaps) treats
them alike, with no second code path.

The robust scale is s = 1.4826 · median |z| per column (1 when the stated σ
is right and the model fits; larger when the model misses an effect, so that
a missing effect's own signature, which sets s, is barely down-weighted).
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .evaluation import column_names

#: median |z| of a standard normal is 0.6745: s = MAD/0.6745 = 1.4826 MAD.
MAD_TO_SIGMA = 1.482602218505602


@dataclasses.dataclass
class RobustWeights:
    """What :func:`huber_channels` down-weighted.

    Attributes:
        threshold: c, in robust standard deviations [-].
        scale: column name -> s, the robust scale of the normalised residuals [-].
        rows: column name -> row indices (from 0) whose residual exceeds c s.
        weights: per channel, the Huber weight w of each element (1 = untouched).
    """

    threshold: float
    scale: dict
    rows: dict
    weights: list

    @property
    def count(self) -> int:
        """Number of down-weighted elements."""
        return sum(len(r) for r in self.rows.values())

    def as_dict(self) -> dict:
        return {"threshold": self.threshold, "scale": dict(self.scale),
                "count": self.count, "rows": {k: list(v) for k, v in self.rows.items()}}


def huber_channels(model, channels, masks, threshold: float):
    """Channels whose outlying elements carry the Huber weight as a larger σ (module doc).

    Args:
        model: the fitted model whose residuals decide.
        channels: the channels with the stated σ
            (:class:`~hydrajax.workflows.fitting.Channel`); pass the same ones on
            every call, so that reweighting starts from the stated noise and does
            not compound.
        masks: each channel's held-out mask (held-out elements carry weight 0 but
            count: a glitch in the confirmation segment must not decide it either).
        threshold: c [-] (> 0), in robust standard deviations.

    Elements of weight 0 that are not held out (masked samples) are left alone.
    Returns the new channels and a :class:`RobustWeights`."""
    if not threshold > 0:
        raise ValueError(f"huber_channels(threshold={threshold}): must be > 0")
    out, scale, rows, weights = [], {}, {}, []
    for c, held in zip(channels, masks):
        obs = np.asarray(c.observed)
        sigma = np.broadcast_to(np.asarray(c.sigma, float), obs.shape)
        z = (np.asarray(c.predict(model)) - obs) / sigma
        used = np.broadcast_to(np.asarray(held, bool), z.shape) | \
            (np.broadcast_to(np.asarray(c.weight), z.shape) > 0)
        z = np.where(np.isfinite(z), z, np.inf)
        names = column_names(c, z.ndim) or [c.name]
        # one column per name (a channel reported whole is one flat column)
        z2, u2 = z.reshape(-1, len(names)), used.reshape(-1, len(names))
        w2 = np.ones(z2.shape)
        for j, nm in enumerate(names):
            zj = np.abs(z2[u2[:, j], j])
            s = MAD_TO_SIGMA * float(np.median(zj[np.isfinite(zj)])) if zj.size else 1.0
            s = s if s > 0 else 1.0
            bound = threshold * s
            over = u2[:, j] & (np.abs(z2[:, j]) > bound)
            w2[over, j] = bound / np.abs(z2[over, j])
            scale[nm] = s
            rows[nm] = np.flatnonzero(over).tolist()
        w = w2.reshape(z.shape)
        weights.append(w)
        new_sigma = sigma / np.sqrt(np.maximum(w, 1e-300))
        out.append(eqx.tree_at(lambda ch: ch.sigma, c, jnp.asarray(new_sigma)))
    return out, RobustWeights(float(threshold), scale, rows, weights)
