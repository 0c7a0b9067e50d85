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
3. Each round: the score (Lagrange-multiplier) statistic of every remaining
   candidate effect at strength 0,
   LM = (J_eᵀ r)² / (σ̂² J_eᵀ(I − P_b)J_e), P_b the projection onto the
   baseline Jacobian's columns and σ̂² = Σr²/(n − p), ≈ χ²(1) when the effect
   is absent (0 when the gradient points out of a one-sided effect's range);
   then every candidate is refitted (one vmapped call) and scored by
   ΔBIC = n ln(RSS₁/RSS₀) + ln n. The best candidate with ΔBIC <
   ``bic_threshold`` and a lower confirmation rms is added; rounds stop when
   none qualifies or after ``max_effects``.
4. The chosen structure is refitted on [0, n_fit) (baseline from the
   selection fit's values) and, like the baseline refitted on [0, n_fit),
   simulated freely over the whole record.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..._checks import ParameterError
from ..fitting import (
    Channel,
    FitParameter,
    FitSettings,
    best_fit,
    fit,
    fit_many,
    stack_channels,
)
from ..fitting.arx import OrderSelection, select_arx_orders
from .data import ActuatorRecord
from .model import (
    BASELINE_FIELDS,
    EFFECTS,
    EffectSlot,
    SampledOutput,
    SlotOutput,
    baseline_parameters,
    build_system,
    simulate_output,
    strength_for,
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
        candidates: names of the effects tried (default all of :data:`EFFECTS`).
    """

    fit_samples: int
    selection_samples: int
    substeps: int
    fit: FitSettings
    max_effects: int = 3
    bic_threshold: float = 2.0
    damping_starts: tuple[float, ...] = (0.1, 0.3, 0.6)
    frequency_factors: tuple[float, ...] = (0.8, 1.0, 1.25)
    candidates: tuple[str, ...] = tuple(EFFECTS)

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
    return {n: float(np.asarray(getattr(system, n)))
            for n in BASELINE_FIELDS + tuple(e.field for e in EFFECTS.values())}


def fit_baseline(record: ActuatorRecord, n: int, settings: ActuatorStudySettings,
                 static_gain: float):
    """Multi-start baseline fit on the first ``n`` samples; (best FitResult, all)."""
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
    results = fit_many(system, baseline_parameters(), [_channel(tau, p, settings.substeps)],
                       settings.fit, starts=np.asarray(starts))
    return best_fit(results), results


def _residual_jacobian(system, n_window, record, substeps, free_fields, effect_fields):
    """(r, J_b, J_e): raw residuals and their Jacobians w.r.t. the free baseline
    fields and the effect fields, at ``system``."""
    tau = jnp.asarray(record.times[:n_window], float)
    obs = jnp.asarray(record.p[:n_window], float)
    out = SampledOutput(substeps)
    fields = tuple(free_fields) + tuple(effect_fields)
    theta0 = jnp.asarray([float(np.asarray(getattr(system, f))) for f in fields])

    @eqx.filter_jit
    def jac(system, theta):
        def res(th):
            s = eqx.tree_at(lambda m: tuple(getattr(m, f) for f in fields), system,
                            tuple(th[i] for i in range(len(fields))))
            return out(s, tau) - obs
        return res(theta), jax.jacfwd(res)(theta)

    r, j = jac(_to_arrays(system), theta0)
    r, j = np.asarray(r), np.asarray(j)
    nb = len(free_fields)
    return r, j[:, :nb], j[:, nb:]


def _to_arrays(tree):
    return jax.tree.map(lambda v: jnp.asarray(v, float) if isinstance(v, float) else v, tree)


def score_statistics(r, jb, je, n_params):
    """LM statistic and the sign of −gradient for every column of ``je``."""
    n = r.shape[0]
    sigma2 = float(r @ r) / max(n - n_params, 1)
    q, _ = np.linalg.qr(jb)
    je_perp = je - q @ (q.T @ je)
    g = je.T @ r
    info = np.sum(je_perp**2, axis=0) * sigma2
    lm = np.where(info > 0, g**2 / np.where(info > 0, info, 1.0), 0.0)
    return lm, -np.sign(g)


def _bic(rss, n, k):
    return n * np.log(rss / n) + k * np.log(n)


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

    base, _ = fit_baseline(record, n_sel, settings, arx.model.static_gain)
    say(f"baseline on [0, {n_sel}): {base.message}, rms {float(base.channel_rms['p']):.4g}")
    current = base.model
    chosen: list[str] = []
    rounds = []
    conf_window = slice(n_sel, n_fit)
    u_fit, tau_fit = u[:n_fit], tau[:n_fit]

    def confirm_rms(system):
        s = build_system(u_fit, tau_fit, _values(system))
        return _rms(simulate_output(s, tau_fit, settings.substeps)[conf_window] - p[conf_window])

    free_fields = list(BASELINE_FIELDS)
    current_rss = float(np.sum(np.asarray(base.channel_residuals["p"]) ** 2))
    current_conf = confirm_rms(current)
    for _ in range(settings.max_effects):
        remaining = [c for c in settings.candidates if c not in chosen]
        if not remaining:
            break
        effect_fields = [EFFECTS[c].field for c in remaining]
        r, jb, je = _residual_jacobian(current, n_sel, record, settings.substeps, free_fields,
                                       effect_fields)
        lm, direction = score_statistics(r, jb, je, len(free_fields))
        # candidate refits, all in one vmapped call
        names = list(EFFECTS)
        chans, starts = [], []
        base_params = baseline_parameters("system.") + [
            EFFECTS[c].parameter("system.") for c in chosen]
        theta_now = [float(np.asarray(getattr(current, f))) for f in free_fields]
        for c in chosen:  # keep chosen effects strictly inside their bounds
            e, j = EFFECTS[c], free_fields.index(EFFECTS[c].field)
            margin = 1e-9 * (e.upper - e.lower)
            theta_now[j] = float(np.clip(theta_now[j], e.lower + margin, e.upper - margin))
        for c in remaining:
            e = EFFECTS[c]
            onehot = np.zeros(len(names))
            onehot[names.index(c)] = 1.0
            chans.append((Channel("p", SlotOutput(settings.substeps),
                                  (jnp.asarray(tau[:n_sel], float), jnp.asarray(onehot),
                                   jnp.asarray(e.lower), jnp.asarray(e.upper)),
                                  p[:n_sel], 1.0, unit="output unit"),))
            starts.append(theta_now + [strength_for(e, e.start)])
        slot_params = base_params + [FitParameter("strength", "strength", -1.0, 1.0, "linear", "1")]
        slot = EffectSlot(current, 0.0)
        res = fit_many(slot, slot_params, stack_channels(chans), settings.fit,
                       starts=np.asarray(starts), batched_channels=True)
        ranking = []
        n = n_sel
        k0 = len(free_fields)
        for i, c in enumerate(remaining):
            ri = res[i]
            e = EFFECTS[c]
            s = float(np.asarray(ri.estimates)[-1])
            value = e.lower + (e.upper - e.lower) * (s + 1) / 2
            fitted = ri.model.with_effect(
                jnp.asarray(np.eye(len(names))[names.index(c)]), e.lower, e.upper)
            rss = float(np.sum(np.asarray(ri.channel_residuals["p"]) ** 2))
            d_bic = float(_bic(rss, n, k0 + 1) - _bic(current_rss, n, k0))
            conf = confirm_rms(fitted)
            lm_i = float(lm[i]) if not (e.one_sided and direction[i] < 0) else 0.0
            ranking.append({"effect": c, "score": lm_i, "value": value, "unit": e.unit,
                            "delta_bic": d_bic, "rms_selection": _rms(
                                np.asarray(ri.channel_residuals["p"])),
                            "rms_confirmation": conf, "converged": bool(ri.converged),
                            "accepted": False, "_model": fitted, "_rss": rss})
        ranking.sort(key=lambda d: d["delta_bic"])
        winner = next((d for d in ranking if d["delta_bic"] < -settings.bic_threshold
                       and d["rms_confirmation"] < current_conf), None)
        for d in ranking:
            say(f"  {d['effect']:>17s}: score {d['score']:9.3g}  dBIC {d['delta_bic']:9.3g}  "
                f"confirmation rms {d['rms_confirmation']:.4g} (now {current_conf:.4g})")
        if winner is not None:
            winner["accepted"] = True
        rounds.append({"confirmation_rms_before": current_conf,
                       "candidates": [{k: v for k, v in d.items() if not k.startswith("_")}
                                      for d in ranking]})
        if winner is None:
            break
        chosen.append(winner["effect"])
        free_fields.append(EFFECTS[winner["effect"]].field)
        current, current_rss, current_conf = winner["_model"], winner["_rss"], \
            winner["rms_confirmation"]
        say(f"added {winner['effect']} = {winner['value']:.4g} {EFFECTS[winner['effect']].unit}")

    # final refits on [0, n_fit): baseline alone and with the chosen effects
    ch_fit = [_channel(tau_fit, p[:n_fit], settings.substeps)]
    base_sys = build_system(u_fit, tau_fit, _values(base.model))
    base_fit = fit(base_sys, baseline_parameters(), ch_fit, settings.fit)
    final_sys = build_system(u_fit, tau_fit, _values(current))
    if chosen:
        final_fit = fit(final_sys, baseline_parameters() + [EFFECTS[c].parameter()
                                                             for c in chosen],
                        ch_fit, settings.fit)
    else:
        final_fit = base_fit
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
