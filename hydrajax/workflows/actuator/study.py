"""Fit the grey-box actuator model to a record, find what the baseline lacks, compare with ARX.

The record's samples are split into three windows (``ActuatorStudySettings``):

* selection  [0, n_sel): baseline fit, score tests and candidate refits;
* confirmation [n_sel, n_fit): a candidate is only accepted if the free
  simulation of the model fitted on the selection window (run over
  [0, n_fit)) has a smaller rms error here;
* test [n_fit, n): never used for any choice; free-simulation rms errors on it
  are reported for the baseline, the augmented model and ARX.

Steps:

1. ARX orders are chosen by free-simulation error on the confirmation window
   and the ARX model refitted on [0, n_fit) (:func:`..fitting.arx.select_arx_orders`).
2. The baseline is fitted on the selection window from several starts
   (frequency from the spectral peak of the output, damping ratios, gain from
   the ARX static gain), best converged fit kept.
3. The effect search (:func:`hydrajax.workflows.effect_search.search`) on
   the selection window, the confirmation window as its held-out rows (a
   channel of weight 0: the free simulation over [0, n_fit) compared on
   [n_sel, n_fit)): each round the score statistic of every remaining
   candidate at strength 0 (scaled by σ̂² = Σr²/(n − p), ≈ χ²(1) when the
   effect is absent; 0 when it could only explain the residuals from the wrong
   side of a one-sided effect's off value), then every remaining candidate is
   refitted in one call (:class:`.model.EffectSlots`: the baseline fit and
   every round run one compiled least-squares program) and scored by
   ΔBIC = n ln(RSS₁/RSS₀) + ln n (noise estimated). The best candidate with
   ΔBIC < −``bic_threshold`` and a lower confirmation rms is added; rounds
   stop when none qualifies or after ``max_effects``.
4. The chosen structure is refitted on [0, n_fit) (baseline from the
   selection fit's values) and, like the baseline refitted on [0, n_fit) in
   the same call, simulated freely over the whole record.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..._checks import ParameterError
from ...systems.actuator_benchmark import EFFECT_FIELDS
from ..effect_search import (
    Refit,
    SearchOptions,
    free_parameters,
    full_parameters,
    search,
    strictly_inside,
)
from ..fitting import (
    Channel,
    FitParameter,
    FitSettings,
    ParameterSet,
    best_fit,
    fit_many,
    stack_channels,
)
from ..fitting.arx import OrderSelection, select_arx_orders
from .data import ActuatorRecord
from .model import (
    BASELINE_FIELDS,
    DEFAULT_CANDIDATES,
    EFFECTS,
    ContinuedOutput,
    EffectSlots,
    SampledOutput,
    SlotGeometry,
    SlotOutput,
    baseline_parameters,
    build_system,
    candidate_slot,
    effect_parameters,
    parameter_slot,
    simulate_output,
)


@dataclasses.dataclass(frozen=True)
class ActuatorStudySettings:
    """How to run the study.

    Attributes:
        fit_samples: n_fit, samples used for any fitting or choice (the rest is the test).
        selection_samples: n_sel < n_fit, samples of the selection window.
        substeps: RK4 steps per sample of the simulation.
        fit: least-squares settings (tolerances, step budget).
        max_effects: most effects added.
        bic_threshold: a candidate must lower the BIC by more than this [-] (> 0).
        damping_starts: ζ of the baseline starting points [-].
        frequency_factors: multiples of the spectral-peak frequency used as starts [-].
        candidates: names of the effects tried (any of :data:`EFFECTS`; default
            :data:`.model.DEFAULT_CANDIDATES`).
    """

    fit_samples: int
    selection_samples: int
    substeps: int
    fit: FitSettings
    max_effects: int = 3
    bic_threshold: float = 2.0
    damping_starts: tuple[float, ...] = (0.1, 0.3, 0.6)
    frequency_factors: tuple[float, ...] = (0.8, 1.0, 1.25)
    candidates: tuple[str, ...] = DEFAULT_CANDIDATES

    def __post_init__(self):
        owner = "ActuatorStudySettings"
        if not 10 < self.selection_samples < self.fit_samples:
            raise ParameterError(f"{owner}(selection_samples={self.selection_samples}): must lie "
                                 f"in (10, fit_samples={self.fit_samples})")
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ParameterError(f"{owner}(substeps={self.substeps!r}): must be an integer >= 1")
        unknown = [c for c in self.candidates if c not in EFFECTS]
        if unknown:
            raise ParameterError(f"{owner}(candidates={list(self.candidates)}): unknown "
                                 f"effect(s) {unknown}; known: {list(EFFECTS)}")
        if not self.bic_threshold > 0:
            raise ParameterError(f"{owner}(bic_threshold={self.bic_threshold}): must be > 0")


@dataclasses.dataclass
class ActuatorStudy:
    """Everything the study found (plain numbers; see :meth:`as_dict`).

    Attributes:
        settings: the settings used.
        arx: the ARX order selection (model refitted on [0, n_fit)).
        baseline: FitResult of the baseline refitted on [0, n_fit).
        final: FitResult of the augmented model on [0, n_fit) (= baseline if no effect).
        effects: names of the effects added, in order.
        rounds: per round, the candidate ranking (list of dicts).
        simulated: dict name -> free simulation over the whole record
            (``baseline``, ``augmented``, ``arx``).
        rms: dict window -> dict name -> rms error (``fit``, ``test``) [output unit].
        final_values, baseline_values: fitted field values of the two models.
    """

    settings: ActuatorStudySettings
    arx: OrderSelection
    baseline: object
    final: object
    effects: list
    rounds: list
    simulated: dict
    rms: dict
    final_values: dict
    baseline_values: dict

    def as_dict(self) -> dict:
        return {
            "windows": {"selection": [0, self.settings.selection_samples],
                        "confirmation": [self.settings.selection_samples,
                                         self.settings.fit_samples],
                        "test": [self.settings.fit_samples, None]},
            "effects": list(self.effects),
            "effect": self.effects[0] if self.effects else "none",
            "rounds": self.rounds,
            "rms": self.rms,
            "arx": {"orders": list(self.arx.orders), **self.arx.model.as_dict(),
                    "order_table": [list(r) for r in self.arx.table]},
            "baseline": self.baseline.as_dict(),
            "augmented": self.final.as_dict(),
            "baseline_values": self.baseline_values,
            "augmented_values": self.final_values,
        }


def _rms(a):
    return float(np.sqrt(np.mean(np.square(a))))


def spectral_peak(y, lowest: float = 0.01, highest: float = 0.25) -> float:
    """Frequency [cycles/sample] of the largest peak of |FFT(y − mean)| in [lowest, highest]."""
    y = np.asarray(y, float)
    spec = np.abs(np.fft.rfft(y - y.mean()))
    f = np.fft.rfftfreq(y.shape[0])
    band = (f >= lowest) & (f <= highest)
    if not np.any(band):
        raise ParameterError(f"spectral_peak: no frequency in [{lowest}, {highest}] for "
                             f"{y.shape[0]} samples")
    return float(f[band][np.argmax(spec[band])])


def _channel(system_times, observed, substeps):
    return Channel("p", SampledOutput(substeps), jnp.asarray(system_times, float), observed, 1.0,
                   unit="output unit")


def _values(system) -> dict:
    return {n: float(np.asarray(getattr(system, n))) for n in BASELINE_FIELDS + EFFECT_FIELDS}


def _slot_count(settings: ActuatorStudySettings) -> int:
    """Effect slots of the selection-window fits, one per effect parameter: a round
    refits the effects added so far and one candidate, at most ``max_effects`` effects
    in all, so as many slots as the ``max_effects`` candidates with the most parameters
    have."""
    sizes = sorted((len(EFFECTS[c].parameters) for c in settings.candidates), reverse=True)
    return max(sum(sizes[:settings.max_effects]), 1)


def _slot_parameters(count: int) -> list[FitParameter]:
    """The parameters of the selection-window fits of :class:`.model.EffectSlots`: the
    baseline's and the ``count`` slots' unscaled u (their bounds are in the geometry)."""
    return baseline_parameters("system.") + [
        FitParameter(f"slot_{k}", f"raw[{k}]", unit="1") for k in range(count)]


def _lanes(settings: ActuatorStudySettings) -> int:
    """Fits per call on the selection window: the baseline's starts or the candidates,
    whichever are more (every call padded to it, so that all share one program)."""
    return max(len(settings.frequency_factors) * len(settings.damping_starts),
               len(settings.candidates))


def _slot_fits(system, record: ActuatorRecord, n: int, settings: ActuatorStudySettings,
               starts, free, geometries, diagnostics: bool = False):
    """Fits of :class:`.model.EffectSlots` on ``system`` to the first ``n`` samples,
    one per row of ``starts`` and ``free`` (θ and free mask over
    :func:`_slot_parameters`), each with its :class:`.model.SlotGeometry`: ONE
    compiled least-squares program for the baseline starts and every round of
    refits, whichever effects are tried. The batch is padded to :func:`_lanes` with
    fits of nothing (every parameter held), which stop at once. A batch of
    :class:`FitResult` (numpy arrays)."""
    k, pad = len(starts), _lanes(settings) - len(starts)
    starts = np.concatenate([starts, np.repeat(np.asarray(starts)[:1], pad, axis=0)])
    free = np.concatenate([free, np.zeros((pad, np.shape(free)[1]), bool)])
    geometries = list(geometries) + [geometries[0]] * pad
    tau, observed = jnp.asarray(record.times[:n], float), record.p[:n]
    chans = [(Channel("p", SlotOutput(settings.substeps), (tau, g), observed, 1.0,
                      unit="output unit"),) for g in geometries]
    count = _slot_count(settings)
    results = fit_many(EffectSlots(system, jnp.zeros(count)), _slot_parameters(count),
                       stack_channels(chans), settings.fit, starts=starts,
                       batched_channels=True, free=free, diagnostics=diagnostics)
    # indexed in numpy from here: no compiled slice per array shape
    return jax.tree.map(np.asarray, results)[:k]


def fit_baseline(record: ActuatorRecord, n: int, settings: ActuatorStudySettings,
                 static_gain: float, *, diagnostics: bool = True):
    """Multi-start baseline fit on the first ``n`` samples; (best FitResult, all), fits
    of the baseline parameters (:func:`baseline_parameters`) of the system. Without
    ``diagnostics`` (no standard errors) it runs the program of the search's refits."""
    u, p, tau = record.u[:n], record.p[:n], record.times[:n]
    f_peak = spectral_peak(p)
    starts = []
    p_range = float(np.max(np.abs(p - p[0])))
    for factor in settings.frequency_factors:
        omega = min(2 * np.pi * f_peak * factor, 1.4)
        for zeta in settings.damping_starts:
            gain = float(np.clip(static_gain / (2 * zeta), -90.0, 90.0))
            if gain == 0.0:
                gain = 1.0
            starts.append([omega, zeta, gain, u[0], p[0], max(3.0 * p_range, 1.0)])
    system = build_system(u, tau, dict(zip(BASELINE_FIELDS, starts[0])))
    nb, count = len(BASELINE_FIELDS), _slot_count(settings)
    theta = np.concatenate([starts, np.zeros((len(starts), count))], axis=1)
    free = np.arange(nb + count) < nb
    results = _slot_fits(system, record, n, settings, theta, np.tile(free, (len(starts), 1)),
                         [SlotGeometry.of([], count)] * len(starts), diagnostics)
    results = eqx.tree_at(lambda r: r.model, results.restricted(range(nb)),
                          results.model.system)
    return best_fit(results), results


def _search_channels(record: ActuatorRecord, settings: ActuatorStudySettings, system):
    """The search's data: the selection window (weight 1; ``system`` is driven by the
    input up to n_sel, as if the record ended there) and the confirmation window
    (weight 0, held out: ``system`` run on freely over [0, n_fit) with the input up
    to n_fit, compared on [n_sel, n_fit)); with their held-out masks."""
    n_sel, n_fit = settings.selection_samples, settings.fit_samples
    tau, p = record.times, record.p
    signal = build_system(record.u[:n_fit], tau[:n_fit], _values(system)).input
    confirmation = Channel("p_confirmation", ContinuedOutput(settings.substeps, n_sel),
                           (signal, jnp.asarray(tau[:n_fit], float)), p[n_sel:n_fit], 1.0,
                           0.0, unit="output unit")
    channels = (_channel(tau[:n_sel], p[:n_sel], settings.substeps), confirmation)
    return channels, (np.zeros(n_sel, bool), np.ones(n_fit - n_sel, bool))


def _refit_in_one_call(record: ActuatorRecord, settings: ActuatorStudySettings):
    """Refit strategy of the search: every candidate of a round on the selection
    window in one least-squares call (:func:`_slot_fits`, the program of the baseline
    fit), each as :class:`.model.EffectSlots` holding the effects added so far
    (:func:`.model.parameter_slot`: the same parametrisation as their
    :class:`FitParameter`) and the candidate (:func:`.model.candidate_slot`), from
    the current values and the candidate's start."""
    n_sel, count = settings.selection_samples, _slot_count(settings)
    nb = len(BASELINE_FIELDS)

    def refit(model, pset, free, candidates):
        now = strictly_inside(ParameterSet(tuple(free_parameters(pset, free))),
                              pset.read(model)[free])
        added = [(pset.parameters[j], parameter_slot(pset.parameters[j]))
                 for j in np.flatnonzero(free[nb:]) + nb]
        u_added = [to_u(v) for (_, (_, to_u)), v in zip(added, now[nb:])]
        held_off = ParameterSet(tuple(p for p, _ in added)).insert(
            model, jnp.zeros(len(added))) if added else model
        starts, geometries, free_rows = [], [], []
        for effect, _ in candidates:
            slots = [candidate_slot(p) for p in effect.parameters]
            u = u_added + [to_u(p.start) for p, (_, to_u) in zip(effect.parameters, slots)]
            starts.append(np.r_[now[:nb], u, np.zeros(count - len(u))])
            geometries.append(SlotGeometry.of([s for _, (s, _) in added]
                                              + [s for s, _ in slots], count))
            free_rows.append(np.arange(nb + count) < nb + len(u))
        res = _slot_fits(held_off, record, n_sel, settings, np.asarray(starts),
                         np.asarray(free_rows), geometries)
        return [Refit(effect, res[i], res[i].model.with_effects(g))
                for i, ((effect, _), g) in enumerate(zip(candidates, geometries))]

    return refit


def _candidates(rnd) -> list[dict]:
    """A search round's refitted candidates, lowest ΔBIC first."""
    score = {s["effect"]: s["score_scaled"] for s in rnd.scores}
    rows = []
    for name, c in rnd.refits.items():
        p, *shape = c.effect.parameters  # the strength first
        rows.append({"effect": name, "score": score[name],
                     "value": float(np.asarray(getattr(c.model, p.target))), "unit": p.unit,
                     **({"shape": {q.name: float(np.asarray(getattr(c.model, q.target)))
                                   for q in shape}} if shape else {}),
                     "delta_bic": c.delta_bic, "rms_selection": c.evaluation.gap_train,
                     "rms_confirmation": c.evaluation.gap_heldout,
                     "converged": bool(c.fit.converged), "accepted": name == rnd.added})
    rows.sort(key=lambda d: d["delta_bic"])
    return rows


def added_line(row: dict) -> str:
    """The progress line for an added candidate (a row of a round's ranking): its
    values, and whether its refit stopped short of convergence (the search takes the
    ΔBIC at the refit's last point, which then understates the gain)."""
    shape = "".join(f", {k} = {v:.4g}" for k, v in row.get("shape", {}).items())
    short = "" if row["converged"] else " (its refit stopped at the step limit, not converged)"
    return f"added {row['effect']} = {row['value']:.4g} {row['unit']}{shape}{short}"


def run_study(record: ActuatorRecord, settings: ActuatorStudySettings, *, progress=None) -> \
        ActuatorStudy:
    """The whole study (module doc) on ``record`` (must have ``p``)."""
    if record.p is None:
        raise ParameterError(f"{record.path}: the record has no output column 'p' to fit")
    if len(record) <= settings.fit_samples:
        raise ParameterError(f"{record.path}: {len(record)} samples; the study needs more than "
                             f"fit_samples = {settings.fit_samples} (the rest is the test window)")
    say = progress or (lambda msg: None)
    n_sel, n_fit = settings.selection_samples, settings.fit_samples
    u, p, tau = record.u, record.p, record.times

    arx = select_arx_orders(u[:n_fit], p[:n_fit], n_sel)
    say(f"ARX orders (na, nb, nk) = {arx.orders}")

    base, _ = fit_baseline(record, n_sel, settings, arx.model.static_gain, diagnostics=False)
    say(f"baseline on [0, {n_sel}): {base.message}, rms {float(base.channel_rms['p']):.4g}")
    rounds = []

    def watch(stage, rnd):
        if stage != "refitted":
            return
        rows = _candidates(rnd)
        now = rnd.before.gap_heldout
        for d in rows:
            say(f"  {d['effect']:>17s}: score {d['score']:9.3g}  dBIC {d['delta_bic']:9.3g}  "
                f"confirmation rms {d['rms_confirmation']:.4g} (now {now:.4g})")
        rounds.append({"confirmation_rms_before": now, "candidates": rows})
        if rnd.added is not None:
            (d,) = [d for d in rows if d["accepted"]]
            say(added_line(d))

    candidates = [EFFECTS[c] for c in settings.candidates]
    pset = ParameterSet.resolve(base.model, full_parameters(baseline_parameters(), candidates))
    channels, masks = _search_channels(record, settings, base.model)
    options = SearchOptions(noise="estimated", bic_threshold=settings.bic_threshold,
                            refit="all", one_sided=True, max_effects=settings.max_effects)
    found = search(base.model, pset, np.arange(len(pset)) < len(BASELINE_FIELDS), candidates,
                   channels, masks, n_sel, _refit_in_one_call(record, settings), options,
                   watch=watch)
    chosen, current = found.added, found.model
    u_fit, tau_fit = u[:n_fit], tau[:n_fit]

    # final refits on [0, n_fit), baseline alone and with the chosen effects: one call,
    # one program (the chosen effects held off in the baseline's fit)
    ch_fit = [_channel(tau_fit, p[:n_fit], settings.substeps)]
    final_set = ParameterSet.resolve(base.model, baseline_parameters() + [
        q for c in chosen for q in effect_parameters(c)])
    nb, fits = len(BASELINE_FIELDS), 1 + bool(chosen)
    pair = fit_many(build_system(u_fit, tau_fit, _values(base.model)), final_set, ch_fit,
                    settings.fit, starts=np.stack([final_set.read(base.model),
                                                   final_set.read(current)])[:fits],
                    free=np.stack([np.arange(len(final_set)) < nb,
                                   np.ones(len(final_set), bool)])[:fits])
    pair = jax.tree.map(np.asarray, pair)
    base_fit, final_fit = pair[0].restricted(range(nb)), pair[fits - 1]
    simulated = {}
    values = {}
    for name, result in (("baseline", base_fit), ("augmented", final_fit)):
        values[name] = _values(result.model)
        simulated[name] = simulate_output(build_system(u, tau, values[name]), tau,
                                          settings.substeps)
    simulated["arx"] = arx.model.simulate(u)
    rms = {w: {k: _rms(v[sl] - p[sl]) for k, v in simulated.items()}
           for w, sl in (("fit", slice(0, n_fit)), ("test", slice(n_fit, None)))}
    say("free-simulation rms on the test window: " + ", ".join(
        f"{k} {v:.4g}" for k, v in rms["test"].items()))
    return ActuatorStudy(settings, arx, base_fit, final_fit, chosen, rounds, simulated, rms,
                         values["augmented"], values["baseline"])
