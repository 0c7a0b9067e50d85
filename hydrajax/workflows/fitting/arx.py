"""Linear ARX models of a sampled single-input single-output record.

The ARX model of orders (n_a, n_b, n_k) is the difference equation

    y[t] + a_1 y[t−1] + … + a_{n_a} y[t−n_a]
        = b_1 u[t−n_k] + … + b_{n_b} u[t−n_k−n_b+1] + c,

fitted by linear least squares on the lagged measured outputs and inputs
(equation error, one-step-ahead), and evaluated by free simulation, i.e. as
an output-error model driven by its own past outputs.

Free simulation (:meth:`ArxModel.simulate`) starts from rest: the first
max(n_a, n_k + n_b − 1) outputs are the steady state for the input held at its
first value, y* = (Σb·u[0] + c)/(1 + Σa), and every later output is computed
from the model's own past outputs only (no measured output is used).

Units are those of the record (the model is unit-free).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable

import numpy as np

from ..._checks import ParameterError


@dataclasses.dataclass(frozen=True)
class ArxModel:
    """A fitted linear difference equation (see module doc).

    Attributes:
        na, nb, nk: orders: output lags, input lags, input delay [samples].
        a: (n_a,) output coefficients a_1 … a_{n_a} [-].
        b: (n_b,) input coefficients b_1 … b_{n_b} [output unit / input unit].
        c: intercept [output unit].
    """

    na: int
    nb: int
    nk: int
    a: np.ndarray
    b: np.ndarray
    c: float

    @property
    def lag(self) -> int:
        """Samples needed before the first prediction: max(n_a, n_k + n_b − 1)."""
        return max(self.na, self.nk + self.nb - 1)

    @property
    def static_gain(self) -> float:
        """Σb / (1 + Σa) [output unit / input unit]."""
        return float(np.sum(self.b) / (1.0 + np.sum(self.a)))

    def is_stable(self) -> bool:
        """All poles (roots of z^{n_a} + a_1 z^{n_a−1} + …) strictly inside the unit circle."""
        return bool(np.all(np.abs(np.roots(np.r_[1.0, self.a])) < 1.0))

    def simulate(self, u) -> np.ndarray:
        """Free simulation from rest for the input ``u`` (n,) (see module doc)."""
        u = np.asarray(u, float)
        y_rest = (np.sum(self.b) * u[0] + self.c) / (1.0 + np.sum(self.a))
        n0 = self.lag
        y = np.empty(u.shape[0])
        y[:min(n0, u.shape[0])] = y_rest
        up = np.r_[np.full(self.nk + self.nb, u[0]), u]  # inputs before the record held
        off = self.nk + self.nb
        for t in range(n0, u.shape[0]):
            past_y = y[t - self.na:t][::-1] if self.na else np.zeros(0)
            idx = off + t - self.nk - np.arange(self.nb)
            y[t] = -self.a @ past_y + self.b @ up[idx] + self.c
        return y

    def predict_one_step(self, u, y) -> np.ndarray:
        """One-step-ahead predictions ŷ[t] from measured past outputs (t >= lag)."""
        phi, _ = _regressors(np.asarray(u, float), np.asarray(y, float), self.na, self.nb,
                             self.nk)
        return phi @ np.r_[self.a, self.b, self.c]

    def as_dict(self) -> dict:
        return {"na": self.na, "nb": self.nb, "nk": self.nk,
                "a": self.a.tolist(), "b": self.b.tolist(), "c": float(self.c)}


def _check_record(u, y, where):
    u, y = np.asarray(u, float), np.asarray(y, float)
    if u.ndim != 1 or u.shape != y.shape:
        raise ParameterError(f"{where}: u and y must be 1-D of equal length, got shapes "
                             f"{u.shape} and {y.shape}")
    for name, v in (("u", u), ("y", y)):
        if not np.all(np.isfinite(v)):
            raise ParameterError(f"{where}: {name} holds non-finite values "
                                 f"(first at index {int(np.flatnonzero(~np.isfinite(v))[0])})")
    return u, y


def _regressors(u, y, na, nb, nk):
    """Rows [−y[t−1] … −y[t−n_a], u[t−n_k] … u[t−n_k−n_b+1], 1] for t = lag … n−1."""
    n0 = max(na, nk + nb - 1)
    t = np.arange(n0, u.shape[0])
    cols = [-y[t - i] for i in range(1, na + 1)] + [u[t - nk - j] for j in range(nb)]
    cols.append(np.ones(t.shape[0]))
    return np.stack(cols, axis=1), y[n0:]


def fit_arx(u, y, na: int, nb: int, nk: int) -> ArxModel:
    """Least-squares ARX fit of orders (n_a >= 0, n_b >= 1, n_k >= 0) to a record (u, y)."""
    if not (isinstance(na, int) and na >= 0 and isinstance(nb, int) and nb >= 1
            and isinstance(nk, int) and nk >= 0):
        raise ParameterError(f"fit_arx(na={na!r}, nb={nb!r}, nk={nk!r}): orders must be "
                             "integers with na >= 0, nb >= 1, nk >= 0")
    u, y = _check_record(u, y, "fit_arx")
    phi, target = _regressors(u, y, na, nb, nk)
    if phi.shape[0] <= phi.shape[1]:
        raise ParameterError(f"fit_arx: {u.shape[0]} samples are too few for orders "
                             f"(na={na}, nb={nb}, nk={nk}): {phi.shape[1]} coefficients from "
                             f"{phi.shape[0]} equations")
    theta = np.linalg.lstsq(phi, target, rcond=None)[0]
    return ArxModel(na, nb, nk, theta[:na].copy(), theta[na:na + nb].copy(), float(theta[-1]))


@dataclasses.dataclass(frozen=True)
class OrderSelection:
    """Result of :func:`select_arx_orders`.

    Attributes:
        model: the ARX model of the chosen orders refitted on the whole record.
        orders: chosen (n_a, n_b, n_k).
        table: one row per candidate: (n_a, n_b, n_k, rms of the free simulation on
            the validation slice [output unit], stable).
        split: first sample of the validation slice.
    """

    model: ArxModel
    orders: tuple[int, int, int]
    table: tuple
    split: int


def select_arx_orders(u, y, split: int, na_range: Iterable[int] = range(1, 6),
                      nb_range: Iterable[int] = range(1, 6),
                      nk_range: Iterable[int] = range(1, 4)) -> OrderSelection:
    """Choose ARX orders by free-simulation error on a validation slice, then refit.

    Rule: each (n_a, n_b, n_k) of the grid is fitted on samples [0, split) and
    simulated freely over the whole record; the orders with the smallest rms
    free-simulation error on [split, n) among the stable fits are chosen and
    refitted on all n samples.
    """
    u, y = _check_record(u, y, "select_arx_orders")
    if not 0 < split < u.shape[0]:
        raise ParameterError(f"select_arx_orders(split={split}): must lie in (0, {u.shape[0]})")
    rows, best = [], None
    for na in na_range:
        for nb in nb_range:
            for nk in nk_range:
                try:
                    m = fit_arx(u[:split], y[:split], na, nb, nk)
                except ParameterError:
                    continue
                stable = m.is_stable()
                rms = (float(np.sqrt(np.mean((m.simulate(u)[split:] - y[split:]) ** 2)))
                       if stable else float("inf"))
                rows.append((na, nb, nk, rms, stable))
                if stable and (best is None or rms < best[3]):
                    best = (na, nb, nk, rms)
    if best is None:
        raise ParameterError("select_arx_orders: no stable ARX model in the order grid")
    orders = best[:3]
    return OrderSelection(fit_arx(u, y, *orders), orders, tuple(rows), split)
