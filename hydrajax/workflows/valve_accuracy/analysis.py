"""Chapter 3 analysis of sweep results: invariance of the model error over the
parameter sets of Table 3.1, the errors at f = f_h/3, the frequency up to which
e_∞ stays below a bound, and the a-priori accuracy chart of Section 3.5.

Everything here reads a labelled sweep dataset (:func:`hydrajax.workflows.sweep.run_sweep`)
and returns plain numbers, lists and dicts (JSON-ready); nothing is plotted.
:func:`accuracy_summary` and :func:`chart_summary` are registered with the sweep engine
as the analyses ``ch3_accuracy`` and ``ch3_chart`` (``[summary] analyses``).

Conventions: the error variables are the sweep's metrics (``e_inf``, ``e_2`` with
variable chamber volumes, ``e_inf_cv``, ``e_2_cv`` with constant volumes); a
scenario whose models did not all succeed has NaN metrics and is left out.
Frequencies are f/f_h (f_h = ω_h/2π, eq. 3.9); between grid points values are
interpolated linearly in log(f/f_h).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import xarray as xr

from ..sweep.analyses import register_analysis

#: The thesis's headline bound (Section 3.4): e_∞ < 10 % up to f_h/3.
THESIS_BOUND = 0.10
THESIS_RATIO = 1.0 / 3.0
#: Chart cells less periodic than this are flagged in query answers.
PERIODICITY_WARNING = 0.01


class ChartQueryError(ValueError):
    """A chart query outside the chart or with invalid values."""


# --- curves and crossings ----------------------------------------------------

def interpolate_log(x, y, x0: float) -> float:
    """y at x0 by linear interpolation in log x over finite points (NaN outside)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(y) & (x > 0)
    x, y = x[ok], y[ok]
    if len(x) == 0 or not (x.min() <= x0 <= x.max()):
        return math.nan
    order = np.argsort(x)
    return float(np.interp(math.log(x0), np.log(x[order]), y[order]))


def crossing(x, y, bound: float) -> dict:
    """Largest x up to which y <= bound holds from the low end of the grid.

    Returns ``{"f_over_fh": value, "status": s}`` with s one of ``"crossed"``
    (value interpolated in log x between the last point below and the first
    above), ``"never_exceeded"`` (value = largest x of the grid: a lower bound),
    ``"exceeded_at_lowest"`` (value NaN) or ``"no_data"``."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) == 0:
        return {"f_over_fh": math.nan, "status": "no_data"}
    order = np.argsort(x)
    x, y = x[order], y[order]
    above = np.nonzero(y > bound)[0]
    if len(above) == 0:
        return {"f_over_fh": float(x[-1]), "status": "never_exceeded"}
    k = int(above[0])
    if k == 0:
        return {"f_over_fh": math.nan, "status": "exceeded_at_lowest"}
    lx = np.log(x[k - 1:k + 1])
    t = (bound - y[k - 1]) / (y[k] - y[k - 1])
    return {"f_over_fh": float(math.exp(lx[0] + t * (lx[1] - lx[0]))), "status": "crossed"}


# --- invariance ----------------------------------------------------------------

def invariance_spread(ds, metrics=("e_inf", "e_2"), set_dim: str = "set") -> dict:
    """Largest relative spread (max − min)/min over the parameter sets.

    For every other grid point (valve, frequency) the sets with a finite metric
    (all models succeeded, i.e. in the stroke where it has end stops) are
    compared; points with fewer than two such sets are skipped. Returns
    ``{"max": …, "per_metric": {m: {"max", "at", "points"}}}``."""
    out, overall = {}, 0.0
    for m in metrics:
        v = ds[m].transpose(set_dim, ...)
        arr = v.values.reshape(v.shape[0], -1)
        n_ok = np.isfinite(arr).sum(axis=0)
        good = n_ok >= 2
        if not good.any():
            out[m] = {"max": math.nan, "at": None, "points": 0}
            continue
        masked = np.where(good, arr, 1.0)
        hi, lo = np.nanmax(masked, axis=0), np.nanmin(masked, axis=0)
        spread = np.where(good, (hi - lo) / lo, -np.inf)
        k = int(np.argmax(spread))
        others = [d for d in v.dims if d != set_dim]
        idx = np.unravel_index(k, [v.sizes[d] for d in others])
        at = {d: _plain(v[d].values[i]) for d, i in zip(others, idx)}
        at["sets_compared"] = int(n_ok.reshape(-1)[k])
        out[m] = {"max": float(spread[k]), "at": at, "points": int(good.sum())}
        overall = max(overall, float(spread[k]))
    return {"max": overall, "per_metric": out}


def deviation_from_reference_set(ds, metric: str, set_dim: str = "set") -> dict:
    """max |e_set − e_reference| / e_reference over the grid, per set (reference:
    the first set), where both are finite; with the number of points compared."""
    v = ds[metric].transpose(set_dim, ...)
    arr = v.values.reshape(v.shape[0], -1)
    ref = arr[0]
    out = {}
    for i, label in enumerate(v[set_dim].values[1:], start=1):
        ok = np.isfinite(arr[i]) & np.isfinite(ref)
        out[str(label)] = {"max_rel_deviation": float(np.max(np.abs(arr[i][ok] - ref[ok]) / ref[ok]))
                           if ok.any() else None, "points": int(ok.sum())}
    return out


# --- the Chapter 3 summary -------------------------------------------------------

@register_analysis("ch3_accuracy")
def accuracy_summary(ds, *, reference_set: str | None = None, bound: float = THESIS_BOUND,
                ratio: float = THESIS_RATIO, freq_dim: str = "f_over_fh", lap_dim: str = "lap",
                set_dim: str = "set") -> dict:
    """The summary.json keys of the Chapter 3 accuracy grid (see module doc)."""
    ref = reference_set if reference_set is not None else str(ds[set_dim].values[0])
    nominal = ds.sel({set_dim: ref})
    x = np.asarray(ds[freq_dim].values, float)
    laps = [str(v) for v in ds[lap_dim].values]

    def per_lap(metric, fn):
        return {lap: fn(nominal[metric].sel({lap_dim: lap}).values) for lap in laps}

    out = {
        "invariance_max_rel_spread": invariance_spread(ds, ("e_inf", "e_2"), set_dim)["max"],
        "invariance_max_rel_spread_constant_volume":
            invariance_spread(ds, ("e_inf_cv", "e_2_cv"), set_dim)["max"],
        "invariance_detail": {
            "variable_volume": invariance_spread(ds, ("e_inf", "e_2"), set_dim),
            "constant_volume": invariance_spread(ds, ("e_inf_cv", "e_2_cv"), set_dim),
            "variable_volume_deviation_from_set_1": deviation_from_reference_set(ds, "e_inf", set_dim),
            "definition": "max over valve and f/f_h of (max − min)/min of the metric over the sets "
                          "whose models all succeeded (at least two sets)",
        },
        "reference_set": ref,
        "e_inf_at_third": per_lap("e_inf", lambda y: interpolate_log(x, y, ratio)),
        "e_2_at_third": per_lap("e_2", lambda y: interpolate_log(x, y, ratio)),
        "e_inf_at_third_constant_volume": per_lap("e_inf_cv", lambda y: interpolate_log(x, y, ratio)),
        "e_2_at_third_constant_volume": per_lap("e_2_cv", lambda y: interpolate_log(x, y, ratio)),
        "f_ratio_at_10pct": per_lap("e_inf", lambda y: crossing(x, y, bound)),
        "f_ratio_at_10pct_constant_volume": per_lap("e_inf_cv", lambda y: crossing(x, y, bound)),
        "thesis_claim": {"statement": f"e_inf < {bound:g} up to f/f_h = {ratio:.4g} (Section 3.4)",
                         "holds_variable_volume": {}, "holds_constant_volume": {}},
        "curves": {
            "f_over_fh": x.tolist(),
            **{lap: {name: _list(nominal[name].sel({lap_dim: lap}).values)
                     for name in ("e_inf", "e_2", "e_inf_cv", "e_2_cv") if name in ds}
               for lap in laps},
        },
        "max_periodicity": {name: _nanmax(ds[f"periodicity_{name}"].values)
                            for name in ("e_inf", "e_2", "e_inf_cv", "e_2_cv")
                            if f"periodicity_{name}" in ds},
    }
    for lap in laps:
        out["thesis_claim"]["holds_variable_volume"][lap] = bool(out["e_inf_at_third"][lap] < bound)
        out["thesis_claim"]["holds_constant_volume"][lap] = bool(
            out["e_inf_at_third_constant_volume"][lap] < bound)
    if "omega_h" in ds and "zeta_h" in ds:
        sets = {}
        for label in ds[set_dim].values:
            sub = ds.sel({set_dim: label})
            sets[str(label)] = {"f_h_Hz": float(np.nanmean(sub["omega_h"].values)) / (2 * math.pi),
                                "zeta_h": float(np.nanmean(sub["zeta_h"].values))}
        out["sets"] = sets
    if "stroke_use" in ds:
        out["stroke"] = {"note": "stroke_use = D/S, D the quasi-static travel over half a period "
                                 "(an upper estimate: the dynamic travel is smaller at high f/f_h); "
                                 "near or above 1 the variable-volume model leaves the stroke",
                         "max_stroke_use": _nanmax(ds["stroke_use"].values)}
    return out


# --- the a-priori chart ------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class AccuracyChart:
    """e_∞ on a grid ζ_h × ε/L × f/f_h (constant chamber volumes, eq. 3.6).

    Attributes:
        zeta: ζ_h grid (ascending). lap_ratio: ε/L grid (ascending).
        f_over_fh: f/f_h grid (ascending). e_inf: array (zeta, lap_ratio, f_over_fh).
        conditions: the configuration the chart was computed from (if stored).
        periodicity: |e(last 2 periods) − e(previous 2)|/e, same shape as ``e_inf``, or None.
    """

    zeta: np.ndarray
    lap_ratio: np.ndarray
    f_over_fh: np.ndarray
    e_inf: np.ndarray
    conditions: dict
    periodicity: np.ndarray | None = None

    @classmethod
    def from_dataset(cls, ds, metric: str = "e_inf_cv", zeta_dim: str = "zeta",
                     lap_dim: str = "lap_ratio", freq_dim: str = "f_over_fh") -> AccuracyChart:
        v = ds[metric].transpose(zeta_dim, lap_dim, freq_dim)
        z, lr, f = (np.asarray(ds[d].values, float) for d in (zeta_dim, lap_dim, freq_dim))
        arr = np.asarray(v.values, float)
        iz, il, jf = np.argsort(z), np.argsort(lr), np.argsort(f)
        conditions = {}
        for key in ("hydrajax_config",):
            if key in ds.attrs:
                conditions["config"] = ds.attrs[key]
        per = None
        if f"periodicity_{metric}" in ds:
            per = np.asarray(ds[f"periodicity_{metric}"].transpose(zeta_dim, lap_dim, freq_dim).values, float)
            per = per[iz][:, il][:, :, jf]
        return cls(z[iz], lr[il], f[jf], arr[iz][:, il][:, :, jf], conditions, per)

    def corner_cells(self, zeta: float, lap_ratio: float):
        """(ζ index pair, ε/L index pair) of the cells the interpolation at a point uses."""
        self._inside(zeta, lap_ratio)
        iz, _ = _bracket(self.zeta, zeta)
        il, _ = _bracket(self.lap_ratio, lap_ratio)
        return slice(iz, iz + 2), slice(il, il + 2)

    def curve(self, zeta: float, lap_ratio: float) -> np.ndarray:
        """e_∞ over ``f_over_fh`` at (ζ_h, ε/L), bilinear in (ζ_h, ε/L)."""
        self._inside(zeta, lap_ratio)
        iz, tz = _bracket(self.zeta, zeta)
        il, tl = _bracket(self.lap_ratio, lap_ratio)
        e = self.e_inf
        return ((1 - tz) * (1 - tl) * e[iz, il] + tz * (1 - tl) * e[iz + 1, il]
                + (1 - tz) * tl * e[iz, il + 1] + tz * tl * e[iz + 1, il + 1])

    def _inside(self, zeta, lap_ratio):
        problems = []
        if not (self.zeta[0] <= zeta <= self.zeta[-1]):
            problems.append(f"zeta_h = {zeta:g} is outside the chart's [{self.zeta[0]:g}, {self.zeta[-1]:g}]")
        if not (self.lap_ratio[0] <= lap_ratio <= self.lap_ratio[-1]):
            problems.append(f"lap ratio eps/L = {lap_ratio:g} is outside the chart's "
                            f"[{self.lap_ratio[0]:g}, {self.lap_ratio[-1]:g}]")
        if problems:
            raise ChartQueryError("; ".join(problems))

    def limit(self, zeta: float, lap_ratio: float, bound: float = THESIS_BOUND) -> dict:
        """Largest f/f_h up to which e_∞ <= ``bound`` (see :func:`crossing`)."""
        if not (bound > 0 and math.isfinite(bound)):
            raise ChartQueryError(f"error bound must be a positive number (got {bound!r})")
        return crossing(self.f_over_fh, self.curve(zeta, lap_ratio), bound)


def query_chart(chart: AccuracyChart, *, zeta: float, lap_ratio: float, bound: float,
                omega_h: float | None = None) -> dict:
    """Answer "up to which input frequency is the simplified model within ``bound``?".

    Args:
        zeta: ζ_h of eq. (3.9) [1]. lap_ratio: ε/L [1] (> 0 underlap).
        bound: the relative error e_∞ allowed [1] (0.1 = 10 %).
        omega_h: ω_h [rad/s] of eq. (3.9); when given, the answer includes f in Hz.

    Returns a dict with ``f_over_fh``, ``status`` (see :func:`crossing`),
    ``message`` (one line for people) and, with ``omega_h``, ``f_max_Hz``.
    Raises :class:`ChartQueryError` when (ζ_h, ε/L) lies outside the chart."""
    if omega_h is not None and not (omega_h > 0 and math.isfinite(omega_h)):
        raise ChartQueryError(f"omega_h must be a positive number in rad/s (got {omega_h!r})")
    res = chart.limit(zeta, lap_ratio, bound)
    f_h = None if omega_h is None else omega_h / (2 * math.pi)
    r = res["f_over_fh"]
    pct = f"{100 * bound:g} %"
    if res["status"] == "crossed":
        msg = f"e_inf <= {pct} up to f/f_h = {r:.3g}"
    elif res["status"] == "never_exceeded":
        msg = f"e_inf <= {pct} over the whole chart, i.e. at least up to f/f_h = {r:.3g} (the chart's end)"
    elif res["status"] == "exceeded_at_lowest":
        msg = (f"e_inf > {pct} already at the chart's lowest f/f_h = {chart.f_over_fh[0]:.3g}; "
               "the chart cannot say below that")
    else:
        msg = "no finite chart values at this point"
    if f_h is not None and math.isfinite(r):
        res["f_max_Hz"] = r * f_h
        msg += f" (f_h = {f_h:.4g} Hz: f <= {r * f_h:.4g} Hz)"
    # Reliability of the chart cells used, up to the answer's frequency.
    cz, cl = chart.corner_cells(zeta, lap_ratio)
    upto = chart.f_over_fh <= (r if math.isfinite(r) else chart.f_over_fh[0])
    warnings = []
    n_failed = int(np.isnan(chart.e_inf[cz, cl][:, :, upto]).sum())
    if n_failed:
        warnings.append(f"{n_failed} chart point(s) used here failed (full model left its valid range)")
    if chart.periodicity is not None:
        per = chart.periodicity[cz, cl][:, :, upto]
        worst = float(np.nanmax(per)) if np.isfinite(per).any() else math.nan
        res["max_periodicity"] = worst
        if worst > PERIODICITY_WARNING:
            warnings.append(f"chart values used here are not periodic to {100 * PERIODICITY_WARNING:g} % "
                            f"(periodicity up to {worst:.2g}); treat the answer as rough")
    res["warnings"] = warnings
    if warnings:
        msg += "; warning: " + "; ".join(warnings)
    res.update(zeta=zeta, lap_ratio=lap_ratio, bound=bound, message=msg)
    return res


def load_chart(path) -> AccuracyChart:
    """The chart stored by ``hydrajax run sweeps/ch3_chart.toml`` in the result folder
    ``path`` (or its ``results.zarr``)."""
    path = Path(path)
    store = path if path.name.endswith(".zarr") else path / "results.zarr"
    if not store.exists():
        raise FileNotFoundError(f"{store}: no chart here; make it with "
                                "`hydrajax run sweeps/ch3_chart.toml` (or pass --chart DIR)")
    ds = xr.open_zarr(store).load()
    missing = [k for k in ("e_inf_cv", "zeta", "lap_ratio", "f_over_fh") if k not in ds.variables]
    if missing:
        raise ValueError(f"{store}: not an accuracy chart (missing {', '.join(missing)}; expected "
                         "the results of a sweep with axes zeta, lap_ratio, f_over_fh and metric "
                         "e_inf_cv)")
    return AccuracyChart.from_dataset(ds)


@register_analysis("ch3_chart")
def chart_summary(ds, bound: float = THESIS_BOUND) -> dict:
    """summary.json keys of the chart sweep: f/f_h at ``bound`` over (ζ_h, ε/L)."""
    chart = AccuracyChart.from_dataset(ds)
    grid = [[chart.limit(z, lr, bound) for lr in chart.lap_ratio] for z in chart.zeta]
    return {
        "chart_bound": bound,
        "zeta": chart.zeta.tolist(),
        "lap_ratio": chart.lap_ratio.tolist(),
        "f_over_fh": chart.f_over_fh.tolist(),
        "f_ratio_at_bound": [[g["f_over_fh"] for g in row] for row in grid],
        "f_ratio_at_bound_status": [[g["status"] for g in row] for row in grid],
        "max_periodicity_e_inf_cv": _nanmax(ds["periodicity_e_inf_cv"].values)
        if "periodicity_e_inf_cv" in ds else None,
        "n_nan": int(np.isnan(chart.e_inf).sum()),
    }


def _bracket(grid, x):
    i = int(np.clip(np.searchsorted(grid, x, side="right") - 1, 0, len(grid) - 2))
    t = (x - grid[i]) / (grid[i + 1] - grid[i])
    return i, float(t)


def _plain(x):
    x = np.asarray(x)
    return x.item() if x.dtype.kind != "U" else str(x)


def _list(a):
    return [None if not np.isfinite(v) else float(v) for v in np.asarray(a, float).ravel()]


def _nanmax(a):
    a = np.asarray(a, float)
    return float(np.nanmax(a)) if np.isfinite(a).any() else None
