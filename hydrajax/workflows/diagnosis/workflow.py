"""The diagnosis loop: calibrate, locate, score, refit, choose, iterate.

    report = diagnose(model, base_params, effects, channels, masks, fit_settings, n_train)

1. the baseline parameters are fitted (training rows only: held-out rows have weight 0);
2. every remaining candidate gets a score test at strength 0 (:mod:`.core`);
3. the ``refit_top`` candidates with the largest significant score are refitted
   fully (baseline parameters and the effect's together);
4. a candidate is *accepted* when its BIC falls by more than ``BIC_STRONG`` (10,
   strong evidence) and the held-out χ² falls too; the accepted one with the
   lowest BIC is added. Candidates within ``BIC_STRONG`` of it are reported as
   ``alternatives`` (the data cannot separate them strongly);
5. repeat on the augmented model until no candidate is significant;
6. an effect added early whose strengths end within ``PRUNE_SE`` (3) standard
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

from .core import (BIC_STRONG, SCORE_LEVEL, bic, effect_columns, evaluate, free_parameters,
                   full_parameters, refit_with, score_tests)
from ..fitting import fit
from ..fitting.parameters import ParameterSet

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


def diagnose(model, base_params, effects, channels, masks, fit_settings, n_train, *,
             library=None, refit_top=2, max_effects=3, locate=None, log=None, use_prior=True):
    """Run the loop (module doc). ``locate(model) -> findings`` describes the residuals.

    Returns a dict: ``effect``, ``effects``, ``ranking`` (per round, every
    candidate with its score statistic and, when refitted, ΔBIC and held-out
    change), ``gap_before``, ``gap_after`` (held-out noise-normalised rms; 1 is
    the noise floor), ``gap_train_before/after``, ``channel_gap_before/after``,
    ``where`` (localisation of the baseline residuals), ``parameters`` (final
    fit), ``suspects``/``alternatives``, and ``models`` (baseline and final, for plots).

    ``library`` (default ``effects``) are the effects whose parameters the
    score test carries (:func:`.core.full_parameters`; the candidates must be
    among them, off in ``model``): diagnoses with the same library, baseline and
    model structure share its compiled program whichever candidates they test.

    With ``use_prior`` every refit also starts from the uncalibrated values of
    the baseline parameters in ``model`` (see :func:`.core.refit_with`)."""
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
    base = fit(model, free_parameters(pset, free), channels, fit_settings)
    refit_settings = dataclasses.replace(
        fit_settings, max_steps=min(fit_settings.max_steps, REFIT_MAX_STEPS))
    state = ("converged" if bool(base.converged) else
             f"not converged in {int(base.num_steps)} steps ({base.message.split('.')[0]})")
    say(f"baseline: {state}, reduced chi2 {float(base.reduced_chi2):.4g}")
    current, current_fit = base.model, base
    ev0 = evaluate(current, channels, masks)
    where = locate(current) if locate is not None else []
    remaining = list(effects)
    added, ranking, suspects, alternatives = [], [], [], {}
    verdict = None
    for round_ in range(max_effects):
        ev = evaluate(current, channels, masks)
        scores = score_tests(current, pset, free, remaining, channels, n_train)
        scores.sort(key=lambda s: -s["score_scaled"])
        sig = [s for s in scores if s["p_value"] < SCORE_LEVEL]
        say(f"round {round_ + 1}: scores " + ", ".join(
            f"{s['effect']} {s['score_scaled']:.3g} (p={s['p_value']:.2g})" for s in scores))
        rows = {s["effect"]: dict(s, round=round_ + 1, refitted=False) for s in scores}
        if not sig:
            ranking.append(list(rows.values()))
            if round_ == 0:
                verdict = "none"
            break
        refits = []
        by_name = {e.name: e for e in remaining}
        k_now = int(np.sum(free))
        bic_now = bic(ev.chi2_train, k_now, n_train)
        for s in sig[:refit_top]:
            eff = by_name[s["effect"]]
            r = refit_with(current, pset, free, eff, channels, refit_settings, start=s["one_step"],
                           prior=prior if use_prior else None)
            e2 = evaluate(r.model, channels, masks)
            d_bic = bic(e2.chi2_train, k_now + len(eff.parameters), n_train) - bic_now
            d_held = e2.chi2_heldout - ev.chi2_heldout
            rows[eff.name].update(refitted=True, delta_bic=d_bic, delta_chi2_heldout=d_held,
                                  converged=bool(r.converged),
                                  gap_heldout=e2.gap_heldout,
                                  estimates=dict(zip(r.names, np.asarray(r.estimates).tolist())))
            note = "" if bool(r.converged) else f" (not converged in {int(r.num_steps)} steps)"
            say(f"  refit {eff.name}: dBIC {d_bic:.4g}, held-out dchi2 {d_held:.4g}, "
                f"gap {e2.gap_heldout:.4g}{note}")
            refits.append((d_bic, d_held, eff, r))
        ranking.append(sorted(rows.values(), key=lambda r: -r["score_scaled"]))
        ok = [x for x in refits if x[0] < -BIC_STRONG and x[1] < 0]
        if not ok:
            if round_ == 0:
                verdict = "cannot tell"
                suspects = [s["effect"] for s in sig]
            break
        ok.sort(key=lambda x: x[0])
        d_bic, _, eff, r = ok[0]
        alternatives[eff.name] = [x[2].name for x in ok[1:] if x[0] - d_bic < BIC_STRONG]
        added.append(eff.name)
        free[effect_columns(pset, eff)] = True
        current, current_fit = r.model, r
        remaining = [e for e in remaining if e.name != eff.name]
        if not remaining:
            break
    ev_end = evaluate(current, channels, masks)
    # backward check: an effect added early may be made redundant by later ones
    # (its strengths end within PRUNE_SE standard errors of the off value)
    final = _params_report(current_fit)
    by_all = {e.name: e for e in effects}
    pruned = []
    for name in added:
        tested = [p for p in by_all[name].parameters if p.score]
        if all(abs(final[f"{name}.{p.name}"]["value"] - p.off)
               < PRUNE_SE * final[f"{name}.{p.name}"]["standard_error"] for p in tested):
            pruned.append(name)
    kept = [a for a in added if a not in pruned]
    return {
        "effect": verdict if verdict is not None else (kept[0] if kept else "none"),
        "effects": kept,
        "pruned": pruned,
        "ranking": ranking,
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
