"""Excitation design for a valve–cylinder–load rig: the multisine that makes the candidate
effects most visible, and told apart, in the record the diagnosis will fit.

The parameters of interest are the candidate effects' strength parameters (the
``score`` parameters of each :class:`~hydrajax.workflows.effect_search.Effect`),
each in units of its assumed strength s: θ = off + s (1 + u), u = 0 at the
assumed strength, so that 1/se(u) is the signal-to-noise ratio of the effect
(its strength over its standard error). The nuisance parameters are what the
diagnosis estimates with them: the rig's calibration (``rig.fit``, e.g.
valve.alpha, cylinder.beta, load.b; for a valve-current command the spool position
per ampere in place of valve.alpha, as the diagnosis calibrates a current record,
:meth:`~hydrajax.workflows.diagnosis.rig.Rig.calibration_names`) and the initial
state (x_p, P_1, P_2).

A current command is designed as the spool position it asks for, x_cmd = K_i i
with K_i = L/i_rated, and written as i = x_cmd/K_i: the plant sees x_cmd either
way, and K_i enters the criterion as a relative gain on x_cmd (its column is
∂y/∂ln K_i, the same at any nominal K_i).

The record is predicted by the diagnosis' own fixed-step RK4
(:func:`~hydrajax.kernel.fixed_step.simulate_fixed_step`, ``substeps`` per
sample, :func:`default_substeps`)
with every candidate at its assumed strength (the local design point); the
observations are x_p/σ_x, P_1/σ_P, P_2/σ_P at the samples. The limits
(:mod:`.limits`) are penalised on that prediction and checked afterwards on an
adaptive solve (:func:`~hydrajax.kernel.simulate.simulate`) of the nominal
plant (effects at strength) and of the baseline.
"""

from __future__ import annotations

import dataclasses
import math
import time

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..._checks import ParameterError
from ...components.inputs.cubic_spline import CubicSplineSignal
from ...kernel.fixed_step import simulate_fixed_step
from ...kernel.simulate import simulate
from ...kernel.solver import SolverSettings
from ...kernel.status import Status
from ..diagnosis.effects import SYSTEM_EFFECTS
from ..diagnosis.generator import TRUTH_SETTINGS, SumOfSines, excitation, hydraulic_frequency
from ..diagnosis.records import COMMAND_COLUMNS, COMMAND_UNITS, DEFAULT_SIGMA
from ..diagnosis.rig import CALIBRATION_PARAMETERS
from ..diagnosis.time_series import INITIAL_STATE
from ..fitting import FitParameter, ParameterSet
from . import criterion as cr
from .excitation import MultisineGrid, frequency_grid, padded, schroeder_phases
from .limits import LIMIT_NAMES, Limits, check_limits, penalty

#: The built-in excitations every design is compared with (phase seed 0, as
#: :func:`~hydrajax.workflows.diagnosis.generator.generate_seeds`).
BUILT_IN = ("multisine", "resonance")
#: Amplitude sums of the candidate starts (flat, Schroeder-phased spectra), as shares
#: of L; 0.8 L is the built-in multisine's. The one with the lowest objective is the start.
START_LEVELS = (0.8, 1.2, 1.6)
#: Command samples per record sample when the limits are checked (the penalty uses
#: :attr:`~.limits.Limits.oversampling`).
CHECK_OVERSAMPLING = 64
#: Amplitude factors SCALE_STEP**k, k < SCALE_TRIES, tried until the checked record
#: respects the limits (:func:`design_excitation`).
SCALE_STEP, SCALE_TRIES = 0.9, 13
#: Default optimiser settings (BFGS; a step is one trial point, accepted or not).
RTOL, ATOL, MAX_STEPS = 1e-4, 1e-4, 100


#: Fewest RK4 steps per sample of the criterion's simulation. A designed command is
#: not known before it is designed, so the diagnosis' measured choice
#: (:func:`~hydrajax.workflows.diagnosis.time_series.chosen_substeps`) cannot be
#: made first; 8 is what that choice gives on the 250 Hz multisine and the 800 Hz
#: resonance records of the test rig with friction at 200 N.
MIN_SUBSTEPS = 8


def default_substeps(rate: float, rig) -> int:
    """RK4 steps per sample of the criterion: at least :data:`MIN_SUBSTEPS`, more when
    ω_h/rate > 0.5."""
    return max(MIN_SUBSTEPS, math.ceil(2 * math.pi * hydraulic_frequency(rig) / rate / 0.5))


def default_band(rig, duration: float, rate: float) -> tuple[float, float]:
    """(f_min, f_max) [Hz]: one period in the record, and 1.25 f_h (past the hydraulic
    resonance) but at most rate/4 (four samples per period)."""
    return 1.0 / duration, min(1.25 * hydraulic_frequency(rig), rate / 4)


def strength_table(rig, effects, strengths=None) -> list[tuple[str, str, float, float]]:
    """(effect, parameter, off, strength s) of every score parameter of ``effects``.

    ``strengths``: ``{effect: {parameter: value}}`` (SI, the parameter's value at the
    assumed strength, i.e. off + s) or ``{effect: value}`` for an effect with one
    strength parameter; default: each parameter's ``typical`` scale (off + typical)."""
    strengths = dict(strengths or {})
    unknown = [e for e in strengths if e not in effects]
    if unknown:
        raise ParameterError(f"strengths: {unknown} are not among the effects {list(effects)}")
    out = []
    for name in effects:
        eff = SYSTEM_EFFECTS[name](rig)
        score = [p for p in eff.parameters if p.score]
        given = strengths.get(name)
        if given is not None and not isinstance(given, dict):
            if len(score) != 1:
                raise ParameterError(f"strengths[{name!r}] = {given!r}: {name} has the strength "
                                     f"parameters {[p.name for p in score]}; give a table")
            given = {score[0].name: given}
        given = given or {}
        extra = [k for k in given if k not in {p.name for p in score}]
        if extra:
            raise ParameterError(f"strengths[{name!r}]: unknown parameter(s) {extra}; expected "
                                 f"some of {[p.name for p in score]}")
        for p in score:
            value = float(given.get(p.name, p.off + p.typical))
            if not math.isfinite(value) or value == p.off:
                raise ParameterError(f"strengths[{name!r}][{p.name!r}] = {value!r} {p.unit}: "
                                     f"expected a finite value other than the off value {p.off}")
            lo = -math.inf if p.lower is None else p.lower
            hi = math.inf if p.upper is None else p.upper
            if not lo <= value <= hi:
                raise ParameterError(f"strengths[{name!r}][{p.name!r}] = {value!r} {p.unit}: "
                                     f"expected within [{lo}, {hi}]")
            out.append((name, p.name, p.off, value - p.off))
    return out


def _check_effects(effects):
    effects = list(effects)
    if not effects:
        raise ParameterError("design: expected at least one candidate effect, got none")
    unknown = [e for e in effects if e not in SYSTEM_EFFECTS]
    if unknown:
        raise ParameterError(f"design: unknown effect(s) {unknown}; expected some of "
                             f"{list(SYSTEM_EFFECTS)}")
    if len(set(effects)) != len(effects):
        raise ParameterError(f"design: effects {effects} name one effect twice")
    return effects


class RigObserver(eqx.Module):
    """The rig's simulate-and-observe function for :mod:`.criterion` (module doc).

    Attributes:
        plant: the nominal plant (every candidate at its assumed strength; the command
            is replaced by the excitation).
        pset: the parameters: interest first (effects), then nuisance.
        base, scale: θ = base + scale · u [SI].
        names, units: of the parameters.
        n_interest: how many are of interest.
        ts: sample times [s]; substeps: RK4 steps per sample.
        sigma: (σ_x [m], σ_P [Pa], σ_P [Pa]).
    """

    plant: object
    pset: ParameterSet = eqx.field(static=True)
    base: np.ndarray
    scale: np.ndarray
    names: tuple = eqx.field(static=True)
    units: tuple = eqx.field(static=True)
    n_interest: int = eqx.field(static=True)
    ts: np.ndarray
    substeps: int = eqx.field(static=True)
    sigma: np.ndarray

    def model(self, signal, u):
        plant = eqx.tree_at(lambda p: p.command, self.plant, signal)
        return self.pset.insert(plant, jnp.asarray(self.base) + jnp.asarray(self.scale) * u)

    def __call__(self, signal, u):
        res = simulate_fixed_step(self.model(signal, u), jnp.asarray(self.ts), self.substeps)
        y = res.states[:, jnp.array([0, 2, 3])] / jnp.asarray(self.sigma)[None, :]
        return y.reshape(-1), res.states


def rig_observer(rig, effects, strengths, ts, substeps: int, sigma=None,
                 command: str = "xv") -> RigObserver:
    """The :class:`RigObserver` of ``rig`` for the candidate ``effects`` at ``strengths``
    (:func:`strength_table`), sample times ``ts`` [s], noise ``sigma``
    (``{"x_p": m, "P_1": Pa, "P_2": Pa}``, default 1 µm, 20 kPa); ``command``: the
    record's command column, which sets the calibration's parameters (module doc).
    The excitation is the spool command [m] in either case."""
    sigma = dict(DEFAULT_SIGMA if sigma is None else sigma)
    table = strength_table(rig, effects, strengths)
    plant = rig.plant(SumOfSines(jnp.zeros(1), jnp.ones(1), jnp.zeros(1)))
    params, base, scale, units = [], [], [], []
    for name in effects:
        eff = SYSTEM_EFFECTS[name](rig)
        values = [p.start if not p.score else
                  next(off + s for e, q, off, s in table if e == name and q == p.name)
                  for p in eff.parameters]
        plant = eff.with_values(plant, values)
        if eff.refit_variant is not None:
            plant = eff.refit_variant(plant)
    for name, pname, off, s in table:
        eff = SYSTEM_EFFECTS[name](rig)
        p = next(q for q in eff.parameters if q.name == pname)
        params.append(FitParameter(f"{name}.{pname}", p.target))
        base.append(off + s)
        scale.append(s)
        units.append(p.unit)
    calibration = rig.calibration_names(command)
    probe = ParameterSet.resolve(plant, [FitParameter(n, CALIBRATION_PARAMETERS[n][0])
                                         for n in calibration])
    for n, v in zip(calibration, probe.read(plant)):
        params.append(FitParameter(n, CALIBRATION_PARAMETERS[n][0]))
        base.append(v)
        scale.append(v if v > 0 else {"load.b": 100.0 * rig.m, "load.k": 1e3}.get(n, 1.0))
        # the gain of a current command acts on a spool-position excitation here: relative
        units.append("1" if n == "valve.current_gain" else CALIBRATION_PARAMETERS[n][1])
    init = ParameterSet.resolve(plant, [FitParameter(f"initial.{k}", INITIAL_STATE[k][0])
                                        for k in ("x_p", "P_1", "P_2")])
    for (k, (path, unit)), v in zip(((k, INITIAL_STATE[k]) for k in ("x_p", "P_1", "P_2")),
                                    init.read(plant)):
        params.append(FitParameter(f"initial.{k}", path))
        base.append(v)
        scale.append(1e-3 * rig.stroke if k == "x_p" else 0.01 * (rig.PS - rig.PR))
        units.append(unit)
    pset = ParameterSet.resolve(plant, params)
    return RigObserver(plant, pset, jnp.asarray(base, float), jnp.asarray(scale, float),
                       pset.names, tuple(units), len(table), jnp.asarray(ts, float), substeps,
                       jnp.array([sigma["x_p"], sigma["P_1"], sigma["P_2"]], float))


@dataclasses.dataclass(frozen=True)
class Assessment:
    """One excitation judged by the criterion and the limits.

    Attributes:
        name: ``"designed"``, ``"start"``, ``"multisine"`` or ``"resonance"``.
        signal: the command [m] (a :class:`SumOfSines`).
        criterion: log det S / n_e [1] (S in units of the assumed strengths).
        standard_error: {effect.parameter: se} [unit of the parameter], all estimated
            jointly with the nuisance parameters.
        snr: {effect.parameter: s/se} [1] at the assumed strength s.
        snr_alone: {effect.parameter: s/se} when that effect is the only candidate
            (still with the nuisance parameters): 1/sqrt(1/S_kk) in strength units.
        correlation: the joint estimate's correlation matrix (interest parameters).
        limits: {limit: {bound, extreme, margin, ok, unit}}, the worst over the
            nominal and the baseline plant's adaptive solves.
        status: {"nominal": Status name, "baseline": Status name} of those solves.
        states: predicted states of the nominal plant at the samples (n, 5) [SI].
        baseline_states: the baseline plant's (n, 5) [SI].
    """

    name: str
    signal: object
    criterion: float
    standard_error: dict
    snr: dict
    snr_alone: dict
    correlation: np.ndarray
    limits: dict
    status: dict
    states: np.ndarray
    baseline_states: np.ndarray

    @property
    def within_limits(self) -> bool:
        return all(v["ok"] for v in self.limits.values()) and all(
            s == Status.SUCCESS.name for s in self.status.values())


@dataclasses.dataclass(frozen=True)
class Design:
    """What :func:`design_excitation` returns.

    Attributes:
        rig: the rig; effects: the candidate names; strengths: {effect.parameter:
            assumed value} [SI].
        duration [s], rate [Hz]; ts: sample times [s].
        grid: the :class:`MultisineGrid`; x: the optimised (w, φ).
        frequencies [Hz], amplitudes [m], phases [rad] of the designed command.
        signal: the designed command (a :class:`SumOfSines` [m]).
        criterion_start, criterion: log det S / n_e of the start and of the design.
        bounds: the limits' bounds (SI); limits_settings: the :class:`Limits`.
        assessments: {"designed", "start", "multisine", "resonance": :class:`Assessment`}.
        optimiser: {result, steps, penalty, autodiff_mode, rtol, atol, max_steps}.
        amplitude_factor: factor the optimised amplitudes were scaled by so that the
            predicted record respects the limits (1 if it already did).
        substeps: RK4 steps per sample of the criterion's simulation.
        seconds: wall time of the design [s].
        command_column: the command a rig plays, ``"xv"`` (spool position [m]) or
            ``"i"`` (valve current [A]).
    """

    rig: object
    effects: tuple
    strengths: dict
    duration: float
    rate: float
    ts: np.ndarray
    grid: MultisineGrid
    x: np.ndarray
    frequencies: np.ndarray
    amplitudes: np.ndarray
    phases: np.ndarray
    signal: object
    criterion_start: float
    criterion: float
    bounds: dict
    limits_settings: Limits
    assessments: dict
    optimiser: dict
    amplitude_factor: float
    substeps: int
    seconds: float
    command_column: str = "xv"

    @property
    def command_gain(self) -> float:
        """Spool position per unit of the command [m/m or m/A]
        (:meth:`~hydrajax.workflows.diagnosis.rig.Rig.command_gain`)."""
        return float(self.rig.command_gain(self.command_column))

    def command(self, rate: float | None = None):
        """(t [s], x_v [m]) of the designed command sampled at ``rate`` [Hz] (default:
        the record's)."""
        rate = self.rate if rate is None else rate
        t = np.arange(int(round(self.duration * rate))) / rate
        return t, np.asarray(eqx.filter_vmap(self.signal)(jnp.asarray(t)))

    def command_samples(self, rate: float | None = None):
        """(t [s], command) to play: :meth:`command` in the unit of
        :attr:`command_column` (x_v [m], or the valve current x_v/K_i [A])."""
        t, xv = self.command(rate)
        return t, xv / self.command_gain

    def playback_error(self, oversampling: int = 8) -> float:
        """max |s(t) − x_v(t)| [m] over the record, s the natural cubic spline through the
        command's samples at the record's rate — the command the diagnosis assumes
        between the samples of a record commanded by ``command.csv``
        (:meth:`~hydrajax.workflows.diagnosis.records.TimeSeries.command`)."""
        t, xv = self.command()
        spline = CubicSplineSignal.through(t, xv)
        dense = jnp.linspace(0.0, float(t[-1]), oversampling * t.size)
        return float(jnp.max(jnp.abs(eqx.filter_vmap(spline)(dense)
                                     - eqx.filter_vmap(self.signal)(dense))))

    def report(self) -> dict:
        """The design as plain data (what ``design.json`` holds)."""
        return {
            "effects": list(self.effects), "strengths": self.strengths,
            "duration": self.duration, "rate": self.rate, "samples": int(self.ts.size),
            "command": {"column": self.command_column, "unit": COMMAND_UNITS[self.command_column],
                        "spool_position_per_unit": self.command_gain},
            "criterion": {"name": "D-optimal: log det S / n_e, S the effects' Fisher "
                                  "information (in units of the assumed strengths) after "
                                  "the baseline calibration and the initial state are "
                                  "profiled out (Schur complement)",
                          "start": self.criterion_start, "designed": self.criterion,
                          **{k: self.assessments[k].criterion for k in BUILT_IN}},
            "excitation": {"frequencies_Hz": self.frequencies, "amplitudes_m": self.amplitudes,
                           "phases_rad": self.phases, "ramp_time_s": self.grid.ramp_time,
                           "amplitude_factor": self.amplitude_factor,
                           "spline_playback_error_m": self.playback_error()},
            "limits": {k: self.assessments["designed"].limits[k] for k in LIMIT_NAMES},
            "optimiser": self.optimiser,
            "substeps": self.substeps,
            "comparison": {k: {"criterion": a.criterion, "standard_error": a.standard_error,
                               "snr": a.snr, "snr_alone": a.snr_alone,
                               "correlation": a.correlation, "within_limits": a.within_limits,
                               "status": a.status,
                               "limits": a.limits}
                           for k, a in self.assessments.items()},
            "seconds": self.seconds,
        }


def design_excitation(rig, effects, duration: float, rate: float, *, strengths=None,
                      limits: Limits | None = None, n_frequencies: int = 8,
                      f_min: float | None = None, f_max: float | None = None, sigma=None,
                      substeps: int | None = None, rtol: float = RTOL, atol: float = ATOL,
                      max_steps: int = MAX_STEPS, autodiff_mode: str = "fwd",
                      check_settings: SolverSettings = TRUTH_SETTINGS, command: str = "xv",
                      log=None) -> Design:
    """The multisine (:mod:`.excitation`) that maximises the D-optimal criterion
    (:mod:`.criterion`) for the candidate ``effects`` on ``rig`` within ``limits``.

    Args:
        rig: the :class:`~hydrajax.workflows.diagnosis.rig.Rig`.
        effects: candidate names (of ``SYSTEM_EFFECTS``).
        duration: record length [s]; rate: sampling rate [Hz].
        strengths: assumed strengths (:func:`strength_table`), default each
            parameter's typical scale.
        limits: :class:`Limits` (default: the module defaults of :mod:`.limits`).
        n_frequencies: lines of the grid; f_min, f_max: its ends [Hz] (default
            :func:`default_band`).
        sigma: noise ``{"x_p": m, "P_1": Pa, "P_2": Pa}`` (default 1 µm, 20 kPa).
        substeps: RK4 steps per sample (default :func:`default_substeps`).
        rtol, atol, max_steps: BFGS settings (:func:`.criterion.optimise`).
        autodiff_mode: ``"fwd"`` or ``"bwd"`` for the criterion's gradient.
        check_settings: the adaptive solve checking the limits.
        command: what the rig plays, ``"xv"`` (spool position) or ``"i"`` (valve
            current, which needs ``rig.rated_current``); the limits and the
            excitation are in spool position either way (module doc).
        log: ``print``-like callable for progress lines, or ``None``.
    """
    t_start = time.perf_counter()
    say = log or (lambda *a: None)
    effects = _check_effects(effects)
    if command not in COMMAND_COLUMNS:
        raise ParameterError(f"design_excitation(command={command!r}): expected one of "
                             f"{list(COMMAND_COLUMNS)}")
    rig.command_gain(command)  # a current command needs the rated current
    for name, v, unit in (("duration", duration, "s"), ("rate", rate, "Hz")):
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise ParameterError(f"design_excitation({name}={v!r}): expected a number > 0 [{unit}]")
    n = int(round(duration * rate))
    if n < 20:
        raise ParameterError(f"design_excitation(duration={duration}, rate={rate}): {n} samples; "
                             "expected at least 20")
    limits = Limits() if limits is None else limits
    lo, hi = default_band(rig, duration, rate)
    f_min = lo if f_min is None else float(f_min)
    f_max = hi if f_max is None else float(f_max)
    if f_max > rate / 2:
        raise ParameterError(f"design_excitation(f_max={f_max}): above the Nyquist frequency "
                             f"rate/2 = {rate / 2} Hz")
    substeps = default_substeps(rate, rig) if substeps is None else substeps
    ts = np.arange(n) / rate
    builtin = {k: excitation(k, rig, duration, np.random.default_rng(0)) for k in BUILT_IN}
    width = max([n_frequencies] + [int(s.frequencies.shape[0]) for s in builtin.values()])
    grid = MultisineGrid(frequency_grid(f_min, f_max, n_frequencies),
                         rig.L / n_frequencies, padding=width - n_frequencies)
    bounds = limits.bounds(rig, f_max)
    obs = rig_observer(rig, effects, strengths, ts, substeps, sigma, command)
    u0 = jnp.zeros(len(obs.names))

    def pen(x, signal, states):
        return penalty(limits, bounds, signal, states, duration, n)

    fn = cr.objective(obs, u0, obs.n_interest, grid.signal, pen)
    # the start: the flat Schroeder-phased spectrum at the level (amplitude sum) of
    # START_LEVELS with the lowest objective
    starts = [grid.parameters(np.full(n_frequencies, k * rig.L / n_frequencies),
                              schroeder_phases(n_frequencies)) for k in START_LEVELS]
    values = [fn(jnp.asarray(x)) for x in starts]
    best = int(np.nanargmin([float(v) for v, _ in values]))
    x0, (v0, (c0, p0)) = starts[best], values[best]
    say(f"start: criterion {float(c0):.4g}, penalty {float(p0):.4g} at amplitude sum "
        f"{START_LEVELS[best]:g} L "
        f"({n_frequencies} lines {f_min:.3g}-{f_max:.3g} Hz, {len(obs.names)} parameters, "
        f"{obs.n_interest} of interest)")
    opt = cr.optimise(fn, x0, rtol=rtol, atol=atol, max_steps=max_steps,
                      autodiff_mode=autodiff_mode)
    say(f"optimiser: {opt.result} after {opt.steps} steps; criterion {opt.criterion:.4g}, "
        f"penalty {opt.penalty:.4g}")
    # the predicted record must respect the limits: scale the amplitudes down until it does
    for k in range(SCALE_TRIES):
        factor = SCALE_STEP ** k
        x = grid.parameters(np.asarray(grid.amplitudes(jnp.asarray(opt.x))) * factor,
                            grid.phases(opt.x))
        designed = assess("designed", grid.signal(jnp.asarray(x)), obs, rig, bounds, duration,
                          CHECK_OVERSAMPLING * n, check_settings)
        if designed.within_limits:
            break
        say(f"limits not met on the predicted record at amplitude factor {factor:.3g}: "
            + ", ".join(k for k, v in designed.limits.items() if not v["ok"]))
    signals = {"start": grid.signal(jnp.asarray(x0))} | {
        k: padded(s, width) for k, s in builtin.items()}
    assessments = {"designed": designed} | {
        k: assess(k, s, obs, rig, bounds, duration, CHECK_OVERSAMPLING * n, check_settings)
        for k, s in signals.items()}
    a = np.asarray(grid.amplitudes(jnp.asarray(x)))
    return Design(rig, tuple(effects), {f"{e}.{p}": off + s for e, p, off, s in
                                        strength_table(rig, effects, strengths)},
                  float(duration), float(rate), ts, grid, x, grid.frequencies, a,
                  np.asarray(grid.phases(x)), grid.signal(jnp.asarray(x)), float(c0),
                  designed.criterion, bounds, limits, assessments,
                  {"result": opt.result, "steps": opt.steps, "criterion": opt.criterion,
                   "penalty": opt.penalty, "autodiff_mode": autodiff_mode, "rtol": rtol,
                   "atol": atol, "max_steps": max_steps},
                  factor, substeps, time.perf_counter() - t_start, command)


def assess(name, signal, obs: RigObserver, rig, bounds, duration, n_command,
           settings: SolverSettings) -> Assessment:
    """The :class:`Assessment` of command ``signal`` (padded to the observer's width)."""
    s, _ = cr.information_jit(obs, signal, jnp.zeros(len(obs.names)), obs.n_interest)
    s = np.asarray(s)
    se_u = cr.standard_errors(s)
    scale = np.asarray(obs.scale)[:obs.n_interest]
    names = obs.names[:obs.n_interest]
    diag = np.diag(s)
    nominal = obs.model(signal, jnp.zeros(len(obs.names)))
    baseline = rig.plant(signal)
    results = {k: simulate(m, jnp.asarray(obs.ts), settings)
               for k, m in (("nominal", nominal), ("baseline", baseline))}
    lims = {}
    for res in results.values():
        for k, v in check_limits(bounds, signal, res.states, duration, n_command).items():
            if k not in lims or not v["margin"] >= lims[k]["margin"]:
                lims[k] = v
    return Assessment(name, signal, float(cr.d_criterion(jnp.asarray(s))),
                      {k: float(abs(sc) * e) for k, sc, e in zip(names, scale, se_u)},
                      {k: float(1 / e) for k, e in zip(names, se_u)},
                      {k: float(np.sqrt(max(d, 0.0))) for k, d in zip(names, diag)},
                      cr.correlations(s), lims,
                      {k: Status(int(r.status)).name for k, r in results.items()},
                      np.asarray(results["nominal"].states),
                      np.asarray(results["baseline"].states))
