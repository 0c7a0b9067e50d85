"""Diagnosis of static servovalve bench curves (leakage, pressure gain, flow gain).

Baseline: the Chapter 4 leakage model (symmetric K, x_0, k, eqs. 4.4–4.12)
fitted to all curves together. Candidates (``effects/``): ``pilot_leakage``
(a constant Q_p added to the leakage curve), ``null_bias`` (the valve sees
x − x_b) and ``hysteresis`` (the valve sees x − x_b − h·d, d = ±1 the sweep
direction of the row, from the sign of the input's change in file order).

Held-out rows: every ``heldout_every``-th row of each curve (the curves hold no
time; interleaving keeps both sweep directions in both sets).

A bench folder (:func:`diagnose_bench_folder`) holds the three curves as
test-bench exports (:data:`BENCH_FILES`), read with the bench noise model
:data:`BENCH_SIGMA`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from jaxtyping import ArrayLike

from ...io.bench_curves import read_bench_curve
from ...io.errors import DataError
from ...units import factor
from ..fitting import FitSettings, ValveTestModel
from ..fitting import leakage as lk
from ..fitting.bench import AbstractSweptBenchModel, BenchCurveData
from .effects import STATIC_EFFECTS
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


class StaticBenchModel(AbstractSweptBenchModel):
    """The Chapter 4 test model plus the static-curve effects (all off = the baseline).

    Attributes:
        test: the :class:`~hydrajax.workflows.fitting.ValveTestModel`.
        null_bias: x_b [A].
        hysteresis: h [A], null offset +h sweeping up, −h sweeping down.
        pilot_leakage: Q_p [m³/s], added to Q_S.
    """

    test: ValveTestModel
    null_bias: ArrayLike = 0.0
    hysteresis: ArrayLike = 0.0
    pilot_leakage: ArrayLike = 0.0

    def shifted(self, x, direction):
        """The input the valve sees, x − x_b − h·direction [A]."""
        return x - self.null_bias - self.hysteresis * direction

    def internal_leakage(self, x, direction, supply):
        return self.test.internal_leakage(self.shifted(x, direction), supply) + self.pilot_leakage

    def load_pressure(self, x, direction, supply):
        return self.test.load_pressure(self.shifted(x, direction), supply)

    def control_flow(self, x, direction, pressure_drop):
        return self.test.control_flow(self.shifted(x, direction), pressure_drop)


def static_effects(curves, rated_input, names=None):
    names = list(STATIC_EFFECTS) if names is None else list(names)
    lk_curve = curves.get("leakage")
    scale = float(np.median(np.abs(lk_curve.y))) if lk_curve is not None else 1e-6
    out = []
    for n in names:
        if n == "pilot_leakage":
            if lk_curve is None:
                continue
            out.append(STATIC_EFFECTS[n](scale))
        else:
            out.append(STATIC_EFFECTS[n](rated_input))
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
                    effects=None, heldout_every=5, fit_settings=DEFAULT_STATIC_FIT,
                    max_effects=3, refit_top=3, log=None):
    """Find what the Chapter 4 model lacks in bench curves ``{kind: BenchCurveData}``.

    Returns the report of :func:`~hydrajax.workflows.diagnosis.workflow.diagnose`.
    Noise levels are the curves' ``sigma``; real curves misfit by far more than
    the noise (quantisation, unmodelled shape), so the gaps are reported in
    units of sigma and the BIC uses the stated sigmas."""
    model = StaticBenchModel(lk.symmetric_model(lk.LeakageParameters(*start)))
    masks, channels = [], []
    for c in curves.values():
        held = (np.arange(c.x.size) % heldout_every) == heldout_every - 1
        masks.append(held)
        channels.append(c.channel((~held).astype(float)))
    n_train = int(sum(np.sum(~m) for m in masks))
    params = lk.symmetric_parameters(prefix="test.valve.")
    return diagnose(model, params, static_effects(curves, rated_input, effects), channels,
                    masks, fit_settings, n_train, refit_top=refit_top, max_effects=max_effects,
                    locate=lambda m: localise_static(curves, m, rated_input), log=log)


def read_bench_folder(folder) -> dict:
    """The bench curves of ``folder`` (:data:`BENCH_FILES`), as
    :class:`~hydrajax.io.bench_curves.BenchCurve` by kind."""
    folder = Path(folder)
    read = {}
    for kind, fname in BENCH_FILES.items():
        f = folder / fname
        if not f.exists():
            raise DataError(f"{folder}: missing bench file {fname!r} (needed: "
                            f"{sorted(BENCH_FILES.values())})")
        read[kind] = read_bench_curve(f, expect_x="current", expect_y=BENCH_QUANTITIES[kind])
    return read


def diagnose_bench_folder(folder, supply_pressure: float, flow_pressure_drop: float,
                          rated_current: float, *, effects=None, log=None) -> dict:
    """:func:`diagnose_static` on the three curves of a bench folder.

    Args:
        folder: holds :data:`BENCH_FILES`.
        supply_pressure: P_S of the leakage and pressure-gain tests [Pa] (P_R = 0).
        flow_pressure_drop: valve pressure drop of the flow-gain test [Pa].
        rated_current: rated input current [A].
        effects: candidate names (default: the static library).

    Returns the report of :func:`diagnose_static` plus ``curves``
    (:class:`BenchCurveData` by kind), ``files`` (path and sha256 of each file
    read), ``sigma`` (:data:`BENCH_SIGMA`), ``supply_pressure``,
    ``flow_pressure_drop`` and ``rated_current``."""
    read = read_bench_folder(folder)
    curves = {kind: BenchCurveData(kind, c.x, c.y, BENCH_SIGMA[kind],
                                   flow_pressure_drop if kind == "flow_gain" else supply_pressure,
                                   FLOW_GAIN_SIGN if kind == "flow_gain" else 1.0)
              for kind, c in read.items()}
    rep = diagnose_static(curves, rated_current, effects=effects, log=log)
    rep.update(curves=curves, sigma=dict(BENCH_SIGMA), supply_pressure=supply_pressure,
               rated_current=rated_current, flow_pressure_drop=flow_pressure_drop,
               files={k: {"path": c.path, "sha256": c.sha256} for k, c in read.items()})
    return rep
