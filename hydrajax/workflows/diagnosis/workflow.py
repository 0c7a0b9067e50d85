"""The diagnosis: calibrate, locate, then the effect search, and the answer.

    report = diagnose(model, base_params, effects, channels, masks, fit_settings, n_train)

1. the baseline parameters are fitted (training rows only: held-out rows have weight 0);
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

* the name of the first effect added;
* ``"none"`` when no candidate's score test is significant (p < ``SCORE_LEVEL``)
  on the calibrated baseline;
* ``"cannot tell"`` when some score test is significant but no refit gives
  strong evidence confirmed on the held-out segment — a weak effect, or one the
  data do not separate from noise; ``suspects`` then lists the candidates in
  score order.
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
    refit_each,
    search,
)
from ..fitting.parameters import ParameterSet

#: Strong evidence on the Kass–Raftery scale: BIC must fall by more than this.
BIC_STRONG = 10.0

#: Step budget of a candidate's refit (each of its starts). A start in the wrong
#: basin (a baseline that absorbed a spool lag into β and b) drives the strength
#: towards its off value, where the bound map keeps the solver from converging;
#: refits from a good start converge in 10–25 steps on the test rigs.
REFIT_MAX_STEPS = 50

#: An added effect whose strengths all end within this many standard errors of
#: their off value is reported as ``pruned`` (not significant in the final model).
PRUNE_SE = 3.0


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
             library=None, refit_top=2, max_effects=3, locate=None, log=None, use_prior=True):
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
    :func:`~hydrajax.workflows.effect_search.refit_with`)."""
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
        fit_settings, max_steps=min(fit_settings.max_steps, REFIT_MAX_STEPS))
    state = ("converged" if bool(base.converged) else
             f"not converged in {int(base.num_steps)} steps ({base.message.split('.')[0]})")
    say(f"baseline: {state}, reduced chi2 {float(base.reduced_chi2):.4g}")
    ev0 = evaluate(base.model, channels, masks)
    where = locate(base.model) if locate is not None else []
    options = SearchOptions(noise="known", bic_threshold=BIC_STRONG, refit="significant",
                            refit_top=refit_top, score_level=SCORE_LEVEL,
                            max_effects=max_effects)
    found = search(base.model, pset, free, effects, channels, masks, n_train,
                   refit_each(channels, refit_settings, prior=prior if use_prior else None),
                   options, watch=_progress(say))
    verdict, suspects = None, []
    if found.rounds and found.rounds[0].added is None:
        first = found.rounds[0]
        verdict = "cannot tell" if first.significant else "none"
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
    }
