"""Which model parameters a fit adjusts: paths into the model pytree, bounds, scaling.

A :class:`FitParameter` names one scalar unknown θ and the leaf or leaves of the
model it is written to:

* ``"null_opening"`` — a field of the model;
* ``"cylinder.bulk_modulus"`` — a field of a sub-module;
* ``"supply_coefficients[0]"`` — one element of an array field;
* ``("supply_coefficients", "return_coefficients")`` — several targets tied to the
  same value; a target that names a whole array field sets every element
  (so a symmetric valve's K fills K_1S, K_2S, K_1R, K_2R at once).

The solver never sees θ itself. It works on an internal variable u built in two
steps, so that parameters of very different magnitude (K ~ 1e-5, k ~ 0.3) are
solved on comparable scales and stay inside their bounds:

1. scaling: s = log θ (``scale="log"``, θ > 0) or s = θ / θ_typ (``"linear"``);
2. bounds on θ map to bounds (s_lo, s_hi) on s, and
   s = c + h·tanh((u − c)/h), c = (s_lo + s_hi)/2, h = (s_hi − s_lo)/2
   (two bounds: s ≈ u near the centre, saturating smoothly at the bounds);
   s = s_lo + softplus(u − s_lo) for a lower bound only, the mirror image for an
   upper bound only, and s = u without bounds.

Covariances are formed in s and mapped to θ with dθ/ds (θ for log scaling,
θ_typ for linear): the bound transform does not distort them.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..._checks import ParameterError

_SEGMENT = re.compile(r"^([A-Za-z_]\w*)((?:\[\d+\])*)$")
_INDEX = re.compile(r"\[(\d+)\]")

SCALES = ("log", "linear")


@dataclasses.dataclass(frozen=True)
class FitParameter:
    """One fitted scalar and where it goes in the model.

    Attributes:
        name: label used in results and reports (e.g. ``"K"``, ``"x0"``).
        targets: path or tuple of paths into the model pytree (see module doc).
        lower: lower bound on θ, in ``unit`` (``None`` = unbounded; > 0 for log scaling).
        upper: upper bound on θ, in ``unit`` (``None`` = unbounded).
        scale: ``"log"`` (θ > 0, solved as log θ) or ``"linear"`` (solved as θ/θ_typ).
        unit: SI unit of θ, for reports (e.g. ``"m^3/(s Pa^0.5 A)"``).
        typical: θ_typ for linear scaling, in ``unit`` (> 0); default: the largest
            finite bound magnitude, else 1.
    """

    name: str
    targets: tuple[str, ...] | str
    lower: float | None = None
    upper: float | None = None
    scale: str = "linear"
    unit: str = ""
    typical: float | None = None

    def __post_init__(self):
        targets = (self.targets,) if isinstance(self.targets, str) else tuple(self.targets)
        object.__setattr__(self, "targets", targets)
        owner = f"FitParameter(name={self.name!r})"
        if not targets:
            raise ParameterError(f"{owner}: targets must name at least one model path")
        for t in targets:
            _parse_path(t, owner)
        if self.scale not in SCALES:
            raise ParameterError(f"{owner}: scale={self.scale!r} must be one of {SCALES}")
        for side in ("lower", "upper"):
            v = getattr(self, side)
            if v is not None:
                if not np.isfinite(v):
                    raise ParameterError(f"{owner}: {side}={v} [{self.unit}] must be finite "
                                         "(use None for no bound)")
                object.__setattr__(self, side, float(v))
        if self.lower is not None and self.upper is not None and not self.lower < self.upper:
            raise ParameterError(f"{owner}: lower={self.lower:g} must be < upper="
                                 f"{self.upper:g} [{self.unit}]")
        if self.scale == "log" and self.lower is not None and self.lower <= 0:
            raise ParameterError(f"{owner}: lower={self.lower:g} [{self.unit}] must be > 0 "
                                 "with scale='log' (the parameter is solved as log θ)")
        if self.scale == "log" and self.upper is not None and self.upper <= 0:
            raise ParameterError(f"{owner}: upper={self.upper:g} [{self.unit}] must be > 0 "
                                 "with scale='log'")
        if self.typical is not None and not (np.isfinite(self.typical) and self.typical > 0):
            raise ParameterError(f"{owner}: typical={self.typical} [{self.unit}] must be > 0")

    # --- scaling -------------------------------------------------------------
    @property
    def typical_value(self) -> float:
        if self.typical is not None:
            return float(self.typical)
        mags = [abs(b) for b in (self.lower, self.upper) if b is not None and b != 0]
        return max(mags) if mags else 1.0

    def _to_s(self, theta):
        return jnp.log(theta) if self.scale == "log" else theta / self.typical_value

    def _from_s(self, s):
        return jnp.exp(s) if self.scale == "log" else s * self.typical_value

    def _s_bounds(self):
        def to_s(v):
            return float(np.log(v)) if self.scale == "log" else v / self.typical_value

        lo = None if self.lower is None else to_s(self.lower)
        hi = None if self.upper is None else to_s(self.upper)
        return lo, hi

    def s_from_u(self, u):
        lo, hi = self._s_bounds()
        if lo is not None and hi is not None:
            c, h = (lo + hi) / 2, (hi - lo) / 2
            return c + h * jnp.tanh((u - c) / h)
        if lo is not None:
            return lo + jax.nn.softplus(u - lo)
        if hi is not None:
            return hi - jax.nn.softplus(hi - u)
        return u

    def u_from_s(self, s):
        lo, hi = self._s_bounds()
        if lo is not None and hi is not None:
            c, h = (lo + hi) / 2, (hi - lo) / 2
            return c + h * jnp.arctanh((s - c) / h)
        if lo is not None:
            return lo + jnp.log(jnp.expm1(s - lo))
        if hi is not None:
            return hi - jnp.log(jnp.expm1(hi - s))
        return s

    def theta_from_u(self, u):
        return self._from_s(self.s_from_u(u))

    def u_from_theta(self, theta):
        return self.u_from_s(self._to_s(theta))

    def check_inside(self, theta, what="initial value"):
        """Raise :class:`ParameterError` unless every θ lies strictly inside the bounds."""
        arr = np.asarray(theta, dtype=float)
        owner = f"FitParameter(name={self.name!r})"
        bad = ~np.isfinite(arr)
        if self.scale == "log":
            bad |= arr <= 0
        if self.lower is not None:
            bad |= arr <= self.lower
        if self.upper is not None:
            bad |= arr >= self.upper
        if np.any(bad):
            vals = ", ".join(f"{v:.6g}" for v in arr.ravel()[bad.ravel()][:4])
            lo = "-inf" if self.lower is None else f"{self.lower:g}"
            hi = "inf" if self.upper is None else f"{self.upper:g}"
            extra = " and > 0 (log scaling)" if self.scale == "log" else ""
            raise ParameterError(
                f"{owner}: {what} {vals} [{self.unit}] is outside the bounds; it must lie "
                f"strictly inside ({lo}, {hi}){extra}")


def _parse_path(path: str, owner: str = "FitParameter"):
    """'a.b[0]' -> (('a', ()), ('b', (0,)))."""
    if not isinstance(path, str) or not path:
        raise ParameterError(f"{owner}: target path {path!r} must be a non-empty string")
    out = []
    for seg in path.split("."):
        m = _SEGMENT.match(seg)
        if not m:
            raise ParameterError(f"{owner}: cannot read target path {path!r} (segment "
                                 f"{seg!r}); expected names joined by '.', each optionally "
                                 "followed by [index], e.g. 'valve.supply_coefficients[0]'")
        out.append((m.group(1), tuple(int(i) for i in _INDEX.findall(m.group(2)))))
    return tuple(out)


def _getter(parsed):
    """Function model -> the leaf named by the attribute part of a parsed path."""
    def get(model):
        obj = model
        for k, (name, idx) in enumerate(parsed):
            obj = obj[name] if isinstance(obj, dict) else getattr(obj, name)
            if k < len(parsed) - 1:
                for i in idx:
                    obj = obj[i]
        return obj
    return get


@dataclasses.dataclass(frozen=True)
class ParameterSet:
    """An ordered set of :class:`FitParameter` resolved against a model (hashable, static).

    Build with :meth:`resolve`; it checks that every path exists and ends at a
    numeric leaf. An index on an inner segment selects an item of a tuple
    (``"terms[0].offset"``); on the last segment, an element of an array.
    """

    parameters: tuple[FitParameter, ...]

    @classmethod
    def resolve(cls, model, parameters: Sequence[FitParameter]) -> ParameterSet:
        parameters = tuple(parameters)
        names = [p.name for p in parameters]
        if len(set(names)) != len(names):
            raise ParameterError(f"fit parameters: names must be unique, got {names}")
        if not parameters:
            raise ParameterError("fit parameters: at least one parameter must be fitted")
        for p in parameters:
            for t in p.targets:
                _resolve_leaf(model, t, p.name)
        return cls(parameters)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def units(self) -> tuple[str, ...]:
        return tuple(p.unit for p in self.parameters)

    def __len__(self):
        return len(self.parameters)

    def read(self, model) -> np.ndarray:
        """Current values θ of the parameters in ``model`` (first element of each target)."""
        vals = []
        for p in self.parameters:
            leaf, idx = _resolve_leaf(model, p.targets[0], p.name)
            arr = np.asarray(leaf, dtype=float)
            vals.append(float(arr[idx]) if idx else float(arr.ravel()[0]))
        return np.asarray(vals)

    def insert(self, model, theta):
        """``model`` with θ written to every target (traceable)."""
        for j, p in enumerate(self.parameters):
            value = theta[..., j]
            for t in p.targets:
                parsed = _parse_path(t, p.name)
                get = _getter(parsed)
                idx = parsed[-1][1]
                leaf = jnp.asarray(get(model), dtype=float)
                if idx:
                    new = leaf.at[idx].set(value)
                else:
                    new = jnp.broadcast_to(value, leaf.shape).astype(float)
                model = eqx.tree_at(get, model, new, is_leaf=lambda x: x is None)
        return model

    def u_from_theta(self, theta):
        return jnp.stack([p.u_from_theta(theta[..., j]) for j, p in enumerate(self.parameters)],
                         axis=-1)

    def theta_from_u(self, u):
        return jnp.stack([p.theta_from_u(u[..., j]) for j, p in enumerate(self.parameters)],
                         axis=-1)

    def s_from_theta(self, theta):
        return jnp.stack([p._to_s(theta[..., j]) for j, p in enumerate(self.parameters)],
                         axis=-1)

    def theta_from_s(self, s):
        return jnp.stack([p._from_s(s[..., j]) for j, p in enumerate(self.parameters)],
                         axis=-1)

    def dtheta_ds(self, theta):
        """dθ/ds per parameter: θ (log) or θ_typ (linear)."""
        return jnp.stack([theta[..., j] if p.scale == "log"
                          else jnp.full_like(theta[..., j], p.typical_value)
                          for j, p in enumerate(self.parameters)], axis=-1)

    def near_bound(self, theta, fraction=1e-4):
        """True where θ lies within ``fraction`` of the bounded range of s from a bound.

        A bounded parameter approaches a bound it is pushed against only
        asymptotically (s = c + h tanh((u − c)/h): within a fraction d of the range
        the fit's sensitivity to u has fallen to about 4d), so the fit stops short of
        it. 1e-4 (sensitivity below 4e-4) catches those: a log-scaled parameter pushed
        against its bound ends 2e-6 of the range away after 200 steps
        (``tests/test_fit_api.py``)."""
        out = []
        for j, p in enumerate(self.parameters):
            lo, hi = p._s_bounds()
            s = p._to_s(theta[..., j])
            span = (hi - lo) if (lo is not None and hi is not None) else 1.0
            flag = jnp.zeros(jnp.shape(s), bool)
            if lo is not None:
                flag |= s - lo <= fraction * span
            if hi is not None:
                flag |= hi - s <= fraction * span
            out.append(flag)
        return jnp.stack(out, axis=-1)

    def check_inside(self, theta, what="initial value"):
        theta = np.asarray(theta, dtype=float)
        for j, p in enumerate(self.parameters):
            p.check_inside(theta[..., j], what)


def _resolve_leaf(model, path, name):
    parsed = _parse_path(path, f"FitParameter(name={name!r})")
    obj = model
    walked = []
    for k, (seg, idx) in enumerate(parsed):
        if isinstance(obj, dict):  # a circuit's nodes or elements, by name
            if seg not in obj:
                where = ".".join(walked) or type(model).__name__
                raise ParameterError(f"FitParameter(name={name!r}): target {path!r}: {where} "
                                     f"has no entry {seg!r}; entries: {list(obj)}")
            obj = obj[seg]
            walked.append(seg)
            continue
        if not hasattr(obj, seg):
            fields = [f.name for f in dataclasses.fields(obj)] if dataclasses.is_dataclass(obj) else []
            where = ".".join(walked) or type(model).__name__
            raise ParameterError(f"FitParameter(name={name!r}): target {path!r}: {where} "
                                 f"({type(obj).__name__}) has no field {seg!r}; fields: {fields}")
        obj = getattr(obj, seg)
        walked.append(seg)
        if k < len(parsed) - 1:
            for i in idx:
                if not isinstance(obj, (tuple, list)) or i >= len(obj):
                    raise ParameterError(f"FitParameter(name={name!r}): target {path!r}: "
                                         f"{seg}[{i}] does not name an item of a tuple")
                obj = obj[i]
    try:
        arr = np.asarray(obj, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"FitParameter(name={name!r}): target {path!r} is "
                             f"{type(obj).__name__}, not a numeric leaf") from None
    idx = parsed[-1][1]
    if idx:
        if len(idx) != arr.ndim or any(i >= n for i, n in zip(idx, arr.shape)):
            raise ParameterError(f"FitParameter(name={name!r}): target {path!r}: index {list(idx)} "
                                 f"is out of range for a leaf of shape {arr.shape}")
    return obj, idx
