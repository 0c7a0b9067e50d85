"""Diagnosis of servovalve bench curves (leakage, pressure gain, flow gain).

Baseline: the Chapter 4 leakage model (symmetric K, x_0, k, eqs. 4.4–4.12)
fitted to all curves together. Candidates (``effects/``): ``pilot_leakage``
(a constant Q_p added to the leakage curve), ``null_bias`` (the valve sees
x − x_b) and ``hysteresis`` (the valve sees x − x_b − h·d, d = ±1 the sweep
direction of the row, from the sign of the input's change in file order); on
curves logged at a known rate, the rate effects ``input_lag``,
``flow_meter_lag`` and ``port_capacitance`` (those curves are simulated in file
order, see :class:`StaticBenchModel`).

Held-out rows: every ``heldout_every``-th row of each curve (interleaving keeps
both sweep directions in both sets), and a whole curve held out for
confirmation where one is named.

A bench folder (:func:`diagnose_bench_folder`) holds the three curves as
test-bench exports (:data:`BENCH_FILES`) and possibly more sweeps (e.g. the
leakage test at other rates), read with the bench noise model
:data:`BENCH_SIGMA`.
"""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from ...io.bench_curves import is_bench_file, read_bench_curve
from ...io.errors import DataError
from ...units import factor
from ..fitting import FitSettings, ValveTestModel
from ..fitting import leakage as lk
from ..fitting.bench import AbstractSweptBenchModel, BenchCurveData
from .effects import RATE_EFFECTS, STATIC_EFFECTS
from .localise import region_shares, statement
from .workflow import diagnose

_GPM = factor("gallon/minute", "m^3/s")
_PSI = factor("psi", "Pa")

#: The files of a bench folder, by curve kind.
BENCH_FILES = {"leakage": "leakage_full_range.txt", "pressure_gain": "pressure_gain.txt",
               "flow_gain": "flow_gain.txt"}
#: What each bench file's Y column measures.
BENCH_QUANTITIES = {"leakage": "flow", "pressure_gain": "pressure", "flow_gain": "flow"}
#: Noise of the bench readings [SI]: 0.005 GPM (leakage), 30 psi (pressure gain),
#: 0.02 GPM (flow gain).
BENCH_SIGMA = {"leakage": 0.005 * _GPM, "pressure_gain": 30 * _PSI, "flow_gain": 0.02 * _GPM}
#: Sign convention of the flow-gain test: the bench counts flow negative for a
#: positive current.
FLOW_GAIN_SIGN = -1.0
#: What the gaps of a static diagnosis measure.
GAP_UNIT = ("rms of (model - measured)/sigma over all curves on the held-out rows "
            "(every 5th row)")


def first_order_lag(u, lag_per_interval):
    """y with τ dy/dt = u − y at rest on the first sample, stepped by implicit Euler over
    each sample interval: y_n = (r y_(n−1) + u_n)/(1 + r), r = τ/Δt = ``lag_per_interval``.
    A ramp of slope s is followed at s·τ behind once the start is forgotten; r = 0 is
    y = u exactly."""
    r = jnp.asarray(lag_per_interval, float)
    u = jnp.asarray(u, float)

    def step(y, un):
        y = (r * y + un) / (1.0 + r)
        return y, y

    return jax.lax.scan(step, u[0], u)[1]


class StaticBenchModel(AbstractSweptBenchModel):
    """The Chapter 4 test model plus the bench-curve effects (all off = the baseline).

    A curve without a time base is a static curve: each row is evaluated on its own.
    A curve logged at a known rate (``sample_interval`` given) is simulated in file
    order, so that the rate effects can act; with those off it gives the static
    values.

    Attributes:
        test: the :class:`~hydrajax.workflows.fitting.ValveTestModel`.
        null_bias: x_b [A].
        hysteresis: h [A], null offset +h sweeping up, −h sweeping down.
        pilot_leakage: Q_p [m³/s], added to Q_S.
        input_lag: τ_i [s], first-order lag of the input the valve sees (pilot stage,
            current driver).
        flow_meter_lag: τ_Q [s], first-order lag of the flow readings (leakage and
            flow-gain curves).
        port_capacitance: C [m³/Pa], compliance V/β of each blocked control port
            (:meth:`~hydrajax.LeakyServovalve.blocked_port_transient`).
    """

    test: ValveTestModel
    null_bias: ArrayLike = 0.0
    hysteresis: ArrayLike = 0.0
    pilot_leakage: ArrayLike = 0.0
    input_lag: ArrayLike = 0.0
    flow_meter_lag: ArrayLike = 0.0
    port_capacitance: ArrayLike = 0.0

    def shifted(self, x, direction, sample_interval=None):
        """The input the valve sees, x − x_b − h·direction [A], lagged by τ_i on a curve
        with a time base."""
        s = x - self.null_bias - self.hysteresis * direction
        if sample_interval is None:
            return s
        return first_order_lag(s, self.input_lag / sample_interval)

    def _meter(self, q, sample_interval):
        return q if sample_interval is None else first_order_lag(
            q, self.flow_meter_lag / sample_interval)

    def _blocked(self, x, direction, supply, sample_interval):
        return self.test.blocked_port_transient(self.shifted(x, direction, sample_interval),
                                                supply, self.port_capacitance / sample_interval)

    def internal_leakage(self, x, direction, supply, sample_interval=None):
        if sample_interval is None:
            q = self.test.internal_leakage(self.shifted(x, direction), supply)
        else:
            q = self._blocked(x, direction, supply, sample_interval)[0]
        return self._meter(q + self.pilot_leakage, sample_interval)

    def load_pressure(self, x, direction, supply, sample_interval=None):
        if sample_interval is None:
            return self.test.load_pressure(self.shifted(x, direction), supply)
        return self._blocked(x, direction, supply, sample_interval)[1]

    def control_flow(self, x, direction, pressure_drop, sample_interval=None):
        q = self.test.control_flow(self.shifted(x, direction, sample_interval), pressure_drop)
        return self._meter(q, sample_interval)


def static_effects(curves, rated_input, names=None):
    """The bench-curve candidates for ``curves`` (``{name: BenchCurveData}``): all that
    apply, or those named. ``pilot_leakage`` needs a leakage curve; the rate effects
    (:data:`~.effects.RATE_EFFECTS`) need a curve with a time base, and
    ``port_capacitance`` a blocked-port (leakage or pressure-gain) one."""
    known = list(STATIC_EFFECTS) + list(RATE_EFFECTS)
    names = known if names is None else list(names)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"unknown bench-curve effect(s) {unknown}; expected some of {known}")
    leak = [c for c in curves.values() if c.kind == "leakage"]
    scale = float(np.median(np.abs(np.concatenate([c.y for c in leak])))) if leak else 1e-6
    timed = [c for c in curves.values() if c.sample_interval is not None]
    blocked = [c for c in timed if c.kind != "flow_gain"]
    out = []
    for n in names:
        if n == "pilot_leakage":
            if leak:
                out.append(STATIC_EFFECTS[n](scale))
        elif n in STATIC_EFFECTS:
            out.append(STATIC_EFFECTS[n](rated_input))
        elif n == "port_capacitance":
            if blocked:
                out.append(RATE_EFFECTS[n](scale, blocked[0].pressure_difference,
                                           blocked[0].sample_interval))
        elif timed:
            out.append(RATE_EFFECTS[n](timed[0].sample_interval))
    return out


def localise_static(curves, model, rated_input, *, min_ratio=1.5, top=6):
    """Where the baseline misses each curve: near/far from null, per sweep direction."""
    findings = []
    for name, c in curves.items():
        ch = c.channel(1.0)
        r = np.asarray(ch.raw_residuals(model)) / c.sigma
        ax = np.abs(c.x)
        regions = {
            f"|x| < 3 % of rated ({0.03 * rated_input * 1e3:.2g} mA)": ax < 0.03 * rated_input,
            "|x| < 10 % of rated": ax < 0.1 * rated_input,
            "|x| > 60 % of rated (far from null)": ax > 0.6 * rated_input,
            "rising sweep": c.direction > 0,
            "falling sweep": c.direction < 0,
        }
        for label, e, s in region_shares(r, regions):
            findings.append({"channel": name, "region": label, "energy_share": e,
                             "sample_share": s, "ratio": e / s,
                             "mean_residual": float(np.mean((r * c.sigma)[regions[label]])),
                             "statement": statement(name, label, e, s)})
        rise, fall = c.direction > 0, c.direction < 0
        if np.any(rise) and np.any(fall):
            near = ax < 0.1 * rated_input
            mr = float(np.mean((r * c.sigma)[near & rise])) if np.any(near & rise) else 0.0
            mf = float(np.mean((r * c.sigma)[near & fall])) if np.any(near & fall) else 0.0
            findings.append({"channel": name, "region": "between sweep directions near null",
                             "mean_residual_rising": mr, "mean_residual_falling": mf,
                             "energy_share": float("nan"), "sample_share": float("nan"),
                             "ratio": float("nan"),
                             "statement": f"near null the mean {name} residual is {mr:.3g} "
                                          f"sweeping up and {mf:.3g} sweeping down [SI]"})
    ranked = [f for f in findings if np.isfinite(f["ratio"]) and f["ratio"] >= min_ratio
              and f["energy_share"] >= 0.2]
    ranked.sort(key=lambda f: -f["energy_share"] * np.log(f["ratio"]))
    return ranked[:top] + [f for f in findings if not np.isfinite(f["ratio"])]


DEFAULT_STATIC_FIT = FitSettings(rtol=1e-10, atol=1e-12, max_steps=300, covariance="residual")


def diagnose_static(curves: dict, rated_input: float, *, start=(3.4e-6, 3e-4, 1.0),
                    effects=None, heldout_every=5, holdout_curve=None,
                    fit_settings=DEFAULT_STATIC_FIT, max_effects=3, refit_top=3, log=None):
    """Find what the Chapter 4 model lacks in bench curves ``{name: BenchCurveData}``.

    Held-out rows: every ``heldout_every``-th row of each curve, and every row of the
    curve named ``holdout_curve`` (a confirmation curve the fits never see).

    Returns the report of :func:`~hydrajax.workflows.diagnosis.workflow.diagnose`,
    plus ``holdout_curve`` (its name, or ``None``).
    Noise levels are the curves' ``sigma``; real curves misfit by far more than
    the noise (quantisation, unmodelled shape), so the gaps are reported in
    units of sigma and the BIC uses the stated sigmas."""
    if holdout_curve is not None and holdout_curve not in curves:
        raise DataError(f"holdout curve {holdout_curve!r}: not among the curves "
                        f"{sorted(curves)}")
    if holdout_curve is not None and len(curves) < 2:
        raise DataError(f"holdout curve {holdout_curve!r}: it is the only curve; nothing "
                        "would be left to fit")
    model = StaticBenchModel(lk.symmetric_model(lk.LeakageParameters(*start)))
    masks, channels = [], []
    for name, c in curves.items():
        held = (np.arange(c.x.size) % heldout_every) == heldout_every - 1
        if name == holdout_curve:
            held = np.ones(c.x.size, bool)
        masks.append(held)
        channels.append(c.channel((~held).astype(float)))
    n_train = int(sum(np.sum(~m) for m in masks))
    params = lk.symmetric_parameters(prefix="test.valve.")
    rep = diagnose(model, params, static_effects(curves, rated_input, effects), channels,
                   masks, fit_settings, n_train, refit_top=refit_top, max_effects=max_effects,
                   locate=lambda m: localise_static(curves, m, rated_input), log=log)
    rep["holdout_curve"] = holdout_curve
    return rep


#: Default rate of the bench's rows [Hz]: the ±5 mA sweeps hold about 100 rows per
#: second of their stated period (see the folder's PROVENANCE); only C/Δt and τ/Δt
#: enter the model, so the rate sets the units of C and τ, not the fit.
BENCH_RATE = 100.0


def read_bench_folder(folder) -> dict:
    """The bench curves of ``folder``, as :class:`~hydrajax.io.bench_curves.BenchCurve`
    by name: the three of :data:`BENCH_FILES` (required), and every other ``*.txt``
    bench export whose name starts with a curve kind (e.g.
    ``leakage_pm5mA_period20.txt``), named by its file stem."""
    folder = Path(folder)
    read = {}
    for kind, fname in BENCH_FILES.items():
        f = folder / fname
        if not f.exists():
            raise DataError(f"{folder}: missing bench file {fname!r} (needed: "
                            f"{sorted(BENCH_FILES.values())})")
        read[kind] = read_bench_curve(f, expect_x="current", expect_y=BENCH_QUANTITIES[kind])
    for f in sorted(folder.glob("*.txt")):
        kind = curve_kind(f.name)
        if f.name in BENCH_FILES.values() or kind is None or not is_bench_file(f):
            continue
        read[f.stem] = read_bench_curve(f, expect_x="current", expect_y=BENCH_QUANTITIES[kind])
    return read


def curve_kind(file_name: str):
    """The curve kind a bench file's name starts with, or ``None``."""
    return next((k for k in BENCH_QUANTITIES if file_name.startswith(k)), None)


def default_holdout(curves: dict):
    """The confirmation curve of a bench folder: the extra leakage sweep with the most
    rows (the slowest: the fit keeps the fastest sweep, where the rate shows most),
    or ``None`` when the folder has no extra curve."""
    extra = [n for n in curves if n not in BENCH_FILES]
    return max(extra, key=lambda n: curves[n].x.size) if extra else None


def diagnose_bench_folder(folder, supply_pressure: float, flow_pressure_drop: float,
                          rated_current: float, *, effects=None, rate=BENCH_RATE,
                          holdout_curve="default", log=None) -> dict:
    """:func:`diagnose_static` on every curve of a bench folder (:func:`read_bench_folder`).

    Args:
        folder: holds :data:`BENCH_FILES` and optionally more bench exports.
        supply_pressure: P_S of the leakage and pressure-gain tests [Pa] (P_R = 0).
        flow_pressure_drop: valve pressure drop of the flow-gain test [Pa].
        rated_current: rated input current [A].
        effects: candidate names (default: the bench-curve library).
        rate: rows per second of every file [Hz] (:data:`BENCH_RATE`); ``None``
            treats the curves as static (no rate effects).
        holdout_curve: the curve held out whole for confirmation; ``"default"``:
            :func:`default_holdout`; ``None``: none.

    Returns the report of :func:`diagnose_static` plus ``curves``
    (:class:`BenchCurveData` by name), ``files`` (path and sha256 of each file
    read), ``sigma`` (:data:`BENCH_SIGMA`), ``supply_pressure``,
    ``flow_pressure_drop``, ``rated_current`` and ``rate``."""
    if rate is not None and not (np.isfinite(rate) and rate > 0):
        raise DataError(f"{folder}: rate {rate}: expected rows per second > 0 [Hz]")
    read = read_bench_folder(folder)
    dt = None if rate is None else 1.0 / rate
    curves = {}
    for name, c in read.items():
        kind = curve_kind(name)
        curves[name] = BenchCurveData(
            kind, c.x, c.y, BENCH_SIGMA[kind],
            flow_pressure_drop if kind == "flow_gain" else supply_pressure,
            FLOW_GAIN_SIGN if kind == "flow_gain" else 1.0, name, dt)
    held = default_holdout(curves) if holdout_curve == "default" else holdout_curve
    rep = diagnose_static(curves, rated_current, effects=effects, holdout_curve=held, log=log)
    rep.update(curves=curves, sigma=dict(BENCH_SIGMA), supply_pressure=supply_pressure,
               rated_current=rated_current, flow_pressure_drop=flow_pressure_drop, rate=rate,
               files={k: {"path": c.path, "sha256": c.sha256} for k, c in read.items()})
    return rep
