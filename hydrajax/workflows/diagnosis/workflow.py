"""The diagnosis: calibrate, locate, then the effect search, and the answer.

    report = diagnose(model, base_params, effects, channels, masks, fit_settings, n_train)

1. the baseline parameters are fitted (training rows only: held-out rows have weight 0);
   with ``robust`` the residuals beyond ``robust`` robust standard deviations
   are then down-weighted (Huber, :func:`~hydrajax.workflows.effect_search.huber_channels`)
   and the baseline refitted, up to ``ROBUST_ITERATIONS`` times until the
   down-weighted rows stop changing; everything after sees those weights;
2. the effect search (:func:`hydrajax.workflows.effect_search.search`) with known
   noise: every remaining candidate gets a score test at strength 0, the
   ``refit_top`` candidates with the largest significant score are refitted
   fully (baseline parameters and the effect's together, from the score test's
   one-step estimate and from the uncalibrated baseline), a candidate is
   *accepted* when its BIC (χ² + p ln n) falls by more than ``BIC_STRONG`` (10,
   strong evidence) and the held-out χ² falls too; the accepted one with the
   lowest BIC is added and candidates within ``BIC_STRONG`` of it are reported
   as ``alternatives`` (the data cannot separate them strongly); repeated on the
   augmented model until no candidate is significant;
3. an effect added early whose strengths end within ``PRUNE_SE`` (3) standard
   errors of the off value in the final fit is made redundant by later ones: it
   is listed in ``pruned``, not in ``effects`` (it stays in the final model at its
   insignificant value).

The answer (``effect``):

* ``"none"`` when the calibrated baseline's held-out residuals are consistent
  with the stated noise alone — their χ² below its Φ(``NOISE_FLOOR_Z``) = 99.87 %
  quantile, about n + 3√(2n) for n held-out residuals
  (:func:`~hydrajax.workflows.effect_search.noise_floor_chi2`; the report's
  ``noise_floor_gap`` is that bound as a gap): whatever a candidate could still
  add is below what the noise lets a record show, however significant its
  score test (a record of thousands of samples makes any small mismatch
  significant — of the command's shape between samples, say); such
  candidates are listed in ``suspects``. The same bound ends the search in
  later rounds: no effect is added to a model already at the noise floor;
* the name of the first effect added (when no refit of the significant
  candidates reaches the noise floor the others are refitted too:
  ``SearchOptions.refit_rest``);
* ``"cannot tell"`` when the baseline is above the noise floor but no refit
  gives strong evidence confirmed on the held-out segment — a weak effect,
  one the data do not separate from noise, one the library lacks, or a bad
  record; ``suspects`` lists the significant candidates in score order.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..effect_search import (
    SCORE_LEVEL,
    SearchOptions,
    evaluate,
    fit_free,
    full_parameters,
    huber_channels,
    noise_floor_chi2,
    refit_each,
    search,
)
from ..fitting.parameters import ParameterSet

#: Strong evidence on the Kass–Raftery scale: BIC must fall by more than this.
BIC_STRONG = 10.0

#: Held-out residuals whose χ² lies below its quantile Φ(NOISE_FLOOR_Z) under noise
#: alone are at the noise floor (module doc).
NOISE_FLOOR_Z = 3.0

#: Huber threshold of ``--robust`` [robust standard deviations]: above Huber's 1.345
#: (95 % efficiency under Gaussian noise) so that a missing effect's signature,
#: which sets the robust scale, keeps its weight; a glitch of tens of σ does not.
HUBER_THRESHOLD = 3.0
#: Most reweighting passes of the robust baseline.
ROBUST_ITERATIONS = 4

#: Step budget of a candidate's refit (each of its starts). A start in the wrong
#: basin (a baseline that absorbed a spool lag into β and b) drives the strength
#: towards its off value, where the bound map keeps the solver from converging;
#: refits from a good start converge in 10–25 steps on the test rigs.
REFIT_MAX_STEPS = 50

#: An added effect whose strengths all end within this many standard errors of
#: their off value is reported as ``pruned`` (not significant in the final model).
PRUNE_SE = 3.0


#: A calibration parameter is *identified* by a record when the fit's SVD finds it
#: determined and its standard error is at most this share of its value; with a
#: larger share it is *weakly identified*; otherwise *not identified*.
IDENTIFIED_RSE = 0.1


def identifiability(result, names) -> dict:
    """Per parameter of ``names`` in the fit ``result``: value, standard error, relative
    standard error, the parameter it correlates with most (and ρ), and the verdict
    ``"identified"`` / ``"weakly identified"`` / ``"not identified"``
    (:data:`IDENTIFIED_RSE`; not identified: the fit's SVD leaves it undetermined,
    :attr:`~hydrajax.workflows.fitting.FitResult.unidentifiable`)."""
    all_names = list(result.names)
    est, se = np.asarray(result.estimates), np.asarray(result.standard_errors)
    ok, corr = np.asarray(result.identifiable), np.asarray(result.correlation)
    out = {}
    for name in names:
        k = all_names.index(name)
        rse = float(se[k] / abs(est[k])) if est[k] != 0 and np.isfinite(se[k]) else float("inf")
        others = [j for j in range(len(all_names)) if j != k]
        j = max(others, key=lambda j: abs(corr[k, j])) if others else None
        verdict = ("not identified" if not ok[k] or not np.isfinite(rse) else
                   "identified" if rse <= IDENTIFIED_RSE else "weakly identified")
        out[name] = {"value": float(est[k]), "standard_error": float(se[k]),
                     "unit": result.units[k], "relative_standard_error": rse,
                     "most_correlated_with": None if j is None else all_names[j],
                     "correlation": None if j is None else float(corr[k, j]),
                     "verdict": verdict}
    return out


def _params_report(result):
    d = result.as_dict()
    return {k: {"value": v["value"], "standard_error": v["standard_error"], "unit": v["unit"]}
            for k, v in d["parameters"].items()}


def _progress(say):
    """Log lines of the search: the round's scores, then each refit."""
    def watch(stage, rnd):
        if stage == "scored":
            say(f"round {rnd.number}: scores " + ", ".join(
                f"{s['effect']} {s['score_scaled']:.3g} (p={s['p_value']:.2g})"
                for s in rnd.scores))
            if rnd.at_noise_floor:
                say(f"  held-out gap {rnd.before.gap_heldout:.4g} σ is at the noise floor: "
                    "no refit")
            return
        for name, c in rnd.refits.items():
            note = "" if bool(c.fit.converged) else \
                f" (not converged in {int(c.fit.num_steps)} steps)"
            say(f"  refit {name}: dBIC {c.delta_bic:.4g}, held-out dchi2 "
                f"{c.delta_chi2_heldout:.4g}, gap {c.evaluation.gap_heldout:.4g} σ{note}")
    return watch


def _ranking(rnd):
    """The round's candidates, largest scaled score first, with their refits."""
    rows = {s["effect"]: dict(s, round=rnd.number, refitted=False) for s in rnd.scores}
    for name, c in rnd.refits.items():
        rows[name].update(refitted=True, delta_bic=c.delta_bic,
                          delta_chi2_heldout=c.delta_chi2_heldout,
                          converged=bool(c.fit.converged),
                          gap_heldout=c.evaluation.gap_heldout,
                          estimates=dict(zip(c.fit.names,
                                             np.asarray(c.fit.estimates).tolist())))
    return sorted(rows.values(), key=lambda r: -r["score_scaled"])


def diagnose(model, base_params, effects, channels, masks, fit_settings, n_train, *,
             library=None, refit_top=2, max_effects=3, locate=None, log=None, use_prior=True,
             robust: float | None = None, identify=()):
    """Run the diagnosis (module doc). ``locate(model) -> findings`` describes the residuals.

    Returns a dict: ``effect``, ``effects``, ``ranking`` (per round, every
    candidate with its score statistic and, when refitted, ΔBIC and held-out
    change), ``gap_before``, ``gap_after`` (held-out noise-normalised rms; 1 is
    the noise floor), ``gap_train_before/after``, ``channel_gap_before/after``,
    ``where`` (localisation of the baseline residuals), ``parameters`` (final
    fit), ``suspects``/``alternatives``, and ``models`` (baseline and final, for plots).

    ``library`` (default ``effects``) are the effects whose parameters the
    score test carries (:func:`~hydrajax.workflows.effect_search.full_parameters`;
    the candidates must be among them, off in ``model``): diagnoses with the
    same library, baseline and model structure share its compiled program
    whichever candidates they test.

    With ``use_prior`` every refit also starts from the uncalibrated values of
    the baseline parameters in ``model`` (see
    :func:`~hydrajax.workflows.effect_search.refit_with`).

    ``robust``: the Huber threshold c (e.g. :data:`HUBER_THRESHOLD`; ``None``: plain
    least squares). The report's ``robust`` then gives c, the robust scale per
    column and the down-weighted rows per column.

    ``identify``: names of baseline parameters whose identifiability by these data
    the report's ``identifiability`` gives (:func:`identifiability`, from the
    final fit: the calibrated baseline when no effect is added)."""
    say = log or (lambda *a: None)
    channels = tuple(channels)
    library = list(effects) if library is None else list(library)
    missing = sorted({e.name for e in effects} - {e.name for e in library})
    if missing:
        raise ValueError(f"diagnose: candidates {missing} are not in the library "
                         f"{[e.name for e in library]}")
    pset = ParameterSet.resolve(model, full_parameters(base_params, library))
    n_base = len(base_params)
    free = np.zeros(len(pset), bool)
    free[:n_base] = True
    prior = pset.read(model)[:n_base]
    base = fit_free(model, pset, free, channels, fit_settings)
    refit_settings = dataclasses.replace(
        fit_settings, step_limit=min(fit_settings.max_steps, REFIT_MAX_STEPS))
    state = ("converged" if bool(base.converged) else
             f"not converged in {int(base.num_steps)} steps ({base.message.split('.')[0]})")
    say(f"baseline: {state}, reduced chi2 {float(base.reduced_chi2):.4g}")
    options = SearchOptions(noise="known", bic_threshold=BIC_STRONG, refit="significant",
                            refit_top=refit_top, score_level=SCORE_LEVEL,
                            max_effects=max_effects, noise_floor_z=NOISE_FLOOR_Z,
                            refit_rest=True)
    stated, robust_report = channels, None
    # with ``robust``: pass 1 takes the Huber weights from the calibrated baseline
    # (whose misfit sets the robust scale), pass 2 from pass 1's final model (which
    # explains the record, so that a glitch stands out against the noise alone)
    for k in range(2 if robust is not None else 1):
        if robust is not None:
            reference, seen = (base.model if k == 0 else found.model), None
            for _ in range(ROBUST_ITERATIONS if k == 0 else 1):
                channels, weights = huber_channels(reference, stated, masks, robust)
                base = fit_free(base.model, pset, free, channels, fit_settings)
                if weights.rows == seen:
                    break
                seen, reference = weights.rows, base.model
            robust_report = weights.as_dict()
            say(f"robust pass {k + 1} (Huber, c = {robust:g} robust sd): scale "
                + ", ".join(f"{n} {v:.3g}" for n, v in weights.scale.items())
                + f"; {weights.count} residuals down-weighted"
                + "".join(f"; {n}: rows {_rows(v)}" for n, v in weights.rows.items() if v)
                + f"; baseline reduced chi2 {float(base.reduced_chi2):.4g}")
        found = search(base.model, pset, free, effects, channels, masks, n_train,
                       refit_each(channels, refit_settings, prior=prior if use_prior else None),
                       options, watch=_progress(say), fit=base)
    ev0 = evaluate(base.model, channels, masks)
    where = locate(base.model) if locate is not None else []
    verdict, suspects = None, []
    if found.rounds and found.rounds[0].added is None:
        first = found.rounds[0]
        verdict = "none" if first.at_noise_floor else "cannot tell"
        suspects = list(first.significant)
    alternatives = {r.added: r.alternatives for r in found.rounds if r.added is not None}
    current, current_fit = found.model, found.fit if found.added else base
    ev_end = evaluate(current, channels, masks)
    # backward check: an effect added early may be made redundant by later ones
    # (its strengths end within PRUNE_SE standard errors of the off value)
    final = _params_report(current_fit)
    by_all = {e.name: e for e in effects}
    pruned = []
    for name in found.added:
        tested = [p for p in by_all[name].parameters if p.score]
        if all(abs(final[f"{name}.{p.name}"]["value"] - p.off)
               < PRUNE_SE * final[f"{name}.{p.name}"]["standard_error"] for p in tested):
            pruned.append(name)
    kept = [a for a in found.added if a not in pruned]
    return {
        "effect": verdict if verdict is not None else (kept[0] if kept else "none"),
        "effects": kept,
        "pruned": pruned,
        "ranking": [_ranking(r) for r in found.rounds],
        "gap_before": ev0.gap_heldout,
        "gap_after": ev_end.gap_heldout,
        "gap_train_before": ev0.gap_train,
        "gap_train_after": ev_end.gap_train,
        "channel_gap_before": ev0.channel_gap_heldout,
        "channel_gap_after": ev_end.channel_gap_heldout,
        "where": where,
        "parameters": final,
        "baseline_parameters": _params_report(base),
        "suspects": suspects,
        "alternatives": alternatives,
        "models": {"baseline": base.model, "final": current},
        "score_level": SCORE_LEVEL,
        "bic_threshold": BIC_STRONG,
        "noise_floor_gap": (float(np.sqrt(noise_floor_chi2(ev0.n_heldout, NOISE_FLOOR_Z)
                                          / ev0.n_heldout)) if ev0.n_heldout else None),
        "at_noise_floor": [r.at_noise_floor for r in found.rounds],
        "robust": robust_report,
        "identifiability": identifiability(current_fit, identify),
        "channels": channels,
    }


def _rows(rows, shown: int = 8) -> str:
    return ", ".join(map(str, rows[:shown])) + (f", … ({len(rows)})" if len(rows) > shown else "")
