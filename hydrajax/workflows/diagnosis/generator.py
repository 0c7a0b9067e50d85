"""Hidden-effect data: simulate a rig with chosen effects at chosen strengths, plus sensor noise.

    data = generate(rig, "multisine", {"coulomb_friction": {"mu": 200.0}}, seed=0)

Excitations a test engineer would use (all spool-position commands [m],
smooth so that the solver does not stall): ``multisine`` (a few sines with
random phases, 0.5–8 Hz, peak about 0.5 L), ``chirp`` (0.5 → 10 Hz, 0.4 L),
``steps`` (smoothed steps between random levels in ±0.5 L, 0.2 s apart) and
``null`` (small motion around null, ±3 % of L) and ``resonance`` (the
multisine plus lines at 0.65 and 0.87 of the hydraulic natural frequency
:func:`hydraulic_frequency`, 0.25 L each; sample at ≥ 8 f_h). Noise: Gaussian,
σ_x = 1 µm on x_p and σ_P = 20 kPa on P_1, P_2 by default; x_v is recorded
without noise (it is the command).
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..._checks import ParameterError
from ...components.inputs.base import AbstractSignal
from ...kernel.simulate import simulate
from ...kernel.solver import SolverSettings
from ...kernel.status import Status
from ...units import factor
from ..fitting import leakage as lk
from ..fitting.bench import BenchCurveData
from .effects import STATIC_EFFECTS, SYSTEM_EFFECTS
from .records import DEFAULT_SIGMA, TimeSeries
from .static import BENCH_SIGMA, FLOW_GAIN_SIGN, StaticBenchModel

EXCITATIONS = ("multisine", "chirp", "steps", "null", "resonance")


def hydraulic_frequency(rig) -> float:
    """Undamped hydraulic natural frequency at mid-stroke [Hz]:
    f_h = √(β (A_1²/V_10 + A_2²/V_20)/m)/(2π)."""
    return float(np.sqrt(rig.beta * (rig.A1 ** 2 / rig.V10 + rig.A2 ** 2 / rig.V20) / rig.m)
                 / (2 * np.pi))


class SumOfSines(AbstractSignal):
    """x(t) = Σ a_j sin(2π f_j t + φ_j) · (1 − e^(−t/t_r)) [m] (ramped in over t_r)."""

    amplitudes: jnp.ndarray
    frequencies: jnp.ndarray
    phases: jnp.ndarray
    ramp_time: float = 0.05
    units: ClassVar[dict] = {"amplitudes": "m", "frequencies": "Hz", "phases": "rad",
                             "ramp_time": "s"}

    def __call__(self, t):
        s = jnp.sum(self.amplitudes * jnp.sin(2 * jnp.pi * self.frequencies * t + self.phases))
        return s * (1.0 - jnp.exp(-t / self.ramp_time))


class Chirp(AbstractSignal):
    """x(t) = a sin(2π (f0 t + (f1 − f0) t²/(2T))) [m], linear sweep f0 → f1 over T."""

    amplitude: float
    f0: float
    f1: float
    duration: float
    units: ClassVar[dict] = {"amplitude": "m", "f0": "Hz", "f1": "Hz", "duration": "s"}

    def __call__(self, t):
        phase = self.f0 * t + (self.f1 - self.f0) * t * t / (2 * self.duration)
        return self.amplitude * jnp.sin(2 * jnp.pi * phase)


class SmoothSteps(AbstractSignal):
    """Steps to ``levels`` [m] at ``times`` [s], each smoothed as a tanh of width ``width`` [s]."""

    times: jnp.ndarray
    levels: jnp.ndarray
    width: float = 0.01
    units: ClassVar[dict] = {"times": "s", "levels": "m", "width": "s"}

    def __call__(self, t):
        jumps = jnp.diff(jnp.concatenate([jnp.zeros(1), self.levels]))
        return jnp.sum(jumps * 0.5 * (1 + jnp.tanh((t - self.times) / self.width)))


def excitation(kind: str, rig, duration: float, rng) -> AbstractSignal:
    """A spool command of the given kind (module doc)."""
    L = rig.L
    if kind == "multisine":
        f = np.array([0.7, 1.9, 3.7, 6.1])
        a = 0.5 * L / len(f) * np.ones_like(f) * 1.6
        return SumOfSines(jnp.asarray(a), jnp.asarray(f), jnp.asarray(rng.uniform(0, 2 * np.pi, f.size)))
    if kind == "chirp":
        return Chirp(0.4 * L, 0.5, 10.0, duration)
    if kind == "steps":
        times = np.arange(0.05, duration, 0.2)
        return SmoothSteps(jnp.asarray(times), jnp.asarray(rng.uniform(-0.5, 0.5, times.size) * L))
    if kind == "resonance":
        # the multisine plus two lines below the hydraulic resonance (0.65 and
        # 0.87 f_h, 0.25 L each), which swing the chamber pressures by about ±15 % of P_S:
        # what a pressure-dependent bulk modulus or a spool lag needs to show
        fh = hydraulic_frequency(rig)
        f = np.array([0.7, 1.9, 3.7, 6.1, 0.65 * fh, 0.87 * fh])
        a = np.array([0.2, 0.2, 0.2, 0.2, 0.25, 0.25]) * L
        return SumOfSines(jnp.asarray(a), jnp.asarray(f), jnp.asarray(rng.uniform(0, 2 * np.pi, f.size)))
    if kind == "null":
        f = np.array([1.3, 3.1, 5.3])
        return SumOfSines(jnp.asarray(0.03 * L / len(f) * np.ones(3) * 1.5), jnp.asarray(f),
                          jnp.asarray(rng.uniform(0, 2 * np.pi, 3)))
    raise ParameterError(f"excitation(kind={kind!r}): expected one of {EXCITATIONS}")


def truth_plant(rig, command, hidden: dict):
    """The rig's plant with the hidden effects set: ``{effect: {parameter: value}}``."""
    plant = rig.plant(command)
    for name, values in hidden.items():
        if name not in SYSTEM_EFFECTS:
            raise ParameterError(f"hidden effect {name!r}: expected one of {list(SYSTEM_EFFECTS)}")
        eff = SYSTEM_EFFECTS[name](rig)
        known = {p.name: p for p in eff.parameters}
        for k in values:
            if k not in known:
                raise ParameterError(f"hidden effect {name!r}: unknown parameter {k!r}; "
                                     f"expected some of {list(known)}")
        plant = eff.with_values(plant, [values.get(p.name, p.off if p.score else p.start)
                                        for p in eff.parameters])
        if eff.refit_variant is not None and any(values.get(p.name, p.off) != p.off
                                                 for p in eff.parameters if p.score):
            plant = eff.refit_variant(plant)
    return plant


#: Settings of the "truth" simulation (tighter than any fit uses).
TRUTH_SETTINGS = SolverSettings("tsit5", 1e-9, 1e-11, 200_000)


def generate(rig, kind: str, hidden: dict | None = None, *, seed: int = 0, duration: float = 1.0,
             rate: float = 400.0, sigma: dict | None = None, phase_seed: int | None = None,
             settings: SolverSettings = TRUTH_SETTINGS) -> TimeSeries:
    """Simulated measurements of ``rig`` under excitation ``kind`` with ``hidden`` effects.

    Args:
        rig: the :class:`~hydrajax.workflows.diagnosis.rig.Rig`.
        kind: one of :data:`EXCITATIONS` (module doc).
        hidden: ``{effect name: {parameter name: value}}`` (SI), e.g.
            ``{"valve_lap": {"lap": -2e-5}}``; ``None`` = no hidden effect.
        seed: noise seed (and phase seed unless ``phase_seed`` is given).
        duration [s], rate [Hz]: length and sampling rate.
        sigma: noise levels ``{"x_p": m, "P_1": Pa, "P_2": Pa}``.
        phase_seed: seed of the excitation's random phases/levels; ``None`` = ``seed``.
    """
    return generate_seeds(rig, kind, hidden, [seed], duration=duration, rate=rate, sigma=sigma,
                          phase_seed=phase_seed, settings=settings)[0]


def generate_seeds(rig, kind: str | AbstractSignal, hidden: dict | None, seeds, *,
                   duration: float = 1.0, rate: float = 400.0, sigma: dict | None = None,
                   phase_seed: int | None = 0,
                   settings: SolverSettings = TRUTH_SETTINGS) -> list[TimeSeries]:
    """One record per noise seed in ``seeds`` (see :func:`generate`).

    ``kind`` may also be a command signal [m] itself (an :class:`AbstractSignal`,
    e.g. a designed excitation's ``signal``, :mod:`hydrajax.workflows.design`);
    its records are labelled ``"given"``.

    With ``phase_seed`` given (default 0) every record has the same excitation and
    the rig is simulated once: the records differ by their noise only (what a
    detection-power study over noise realisations needs). With ``phase_seed=None``
    each seed also draws its own phases (one simulation per seed)."""
    hidden = hidden or {}
    given = kind if isinstance(kind, AbstractSignal) else None
    kind = "given" if given is not None else kind
    sigma = dict(DEFAULT_SIGMA if sigma is None else sigma)
    ts = np.arange(int(round(duration * rate))) / rate
    cache = {}
    out = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        key = phase_seed
        if key not in cache or phase_seed is None:
            command = given if given is not None else excitation(
                kind, rig, duration, rng if phase_seed is None else np.random.default_rng(phase_seed))
            plant = truth_plant(rig, command, hidden)
            res = simulate(plant, jnp.asarray(ts), settings)
            if int(res.status) != Status.SUCCESS:
                raise ParameterError(f"generate({kind!r}, {hidden}): the rig simulation stopped "
                                     f"({Status(int(res.status)).name}); lower the excitation "
                                     "or strength")
            cache[key] = (np.asarray(res.states),
                          np.asarray(eqx.filter_vmap(command)(jnp.asarray(ts))))
        y, xv = cache[key]
        xp = y[:, 0] + rng.normal(0, sigma["x_p"], ts.size)
        p1 = y[:, 2] + rng.normal(0, sigma["P_1"], ts.size)
        p2 = y[:, 3] + rng.normal(0, sigma["P_2"], ts.size)
        out.append(TimeSeries(ts, xv, xp, p1, p2, source=f"generated {kind} seed {seed}",
                              truth={"hidden": hidden, "sigma": sigma, "excitation": kind,
                                     "phase_seed": seed if phase_seed is None else phase_seed}))
    return out


def generate_bench_curves(hidden: dict | None = None, *, seed: int = 0, points: int = 400,
                          rated_input: float = 0.025, params=(3.4e-6, 5e-4, 0.6),
                          supply_pressure: float = 2980 * factor("psi", "Pa"),
                          flow_pressure_drop: float = 1000 * factor("psi", "Pa"),
                          sigma=None):
    """Static bench curves (leakage, pressure gain, flow gain) of a Chapter 4 valve with
    hidden static effects, each swept up then down over ±rated_input (``points`` rows),
    plus Gaussian noise (default the bench's, :data:`~.static.BENCH_SIGMA`: 0.005 GPM,
    30 psi, 0.02 GPM).

    ``hidden``: ``{"pilot_leakage": {"Q_p": m³/s}, "null_bias": {"x_b": A},
    "hysteresis": {"h": A}}``. Returns ``{kind: BenchCurveData}``."""
    sigma = sigma or BENCH_SIGMA
    hidden = hidden or {}
    values = {"pilot_leakage": 0.0, "null_bias": 0.0, "hysteresis": 0.0}
    keys = {"pilot_leakage": "Q_p", "null_bias": "x_b", "hysteresis": "h"}
    for name, v in hidden.items():
        if name not in STATIC_EFFECTS:
            raise ParameterError(f"hidden static effect {name!r}: expected one of "
                                 f"{list(STATIC_EFFECTS)}")
        values[name] = float(v[keys[name]])
    model = StaticBenchModel(lk.symmetric_model(lk.LeakageParameters(*params)),
                             values["null_bias"], values["hysteresis"], values["pilot_leakage"])
    rng = np.random.default_rng(seed)
    half = points // 2
    up = np.linspace(-rated_input, rated_input, half)
    # dense near null, where the curves change fastest
    up = rated_input * np.sign(up / rated_input) * np.abs(up / rated_input) ** 2
    x = np.concatenate([up, up[::-1]])
    out = {}
    for kind, dp, sign in (("leakage", supply_pressure, 1.0),
                           ("pressure_gain", supply_pressure, 1.0),
                           ("flow_gain", flow_pressure_drop, FLOW_GAIN_SIGN)):
        c0 = BenchCurveData(kind, x, np.zeros_like(x), sigma[kind], dp, sign)
        y = np.asarray(c0.predict(model)) + rng.normal(0, sigma[kind], x.size)
        out[kind] = BenchCurveData(kind, x, y, sigma[kind], dp, sign)
    return out
