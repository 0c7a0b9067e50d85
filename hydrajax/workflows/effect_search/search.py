"""The search loop: score every remaining candidate, refit, choose by BIC and held-out rows.

    result = search(model, pset, free, candidates, channels, masks, n_train, refit, options)

Starting from a calibrated ``model`` (every candidate off), each round

1. evaluates the current model (:func:`.evaluation.evaluate`: χ² on the
   training rows and on the held-out rows, which carry weight 0 in the
   channels and are marked by ``masks``);
2. runs the score test of every remaining candidate (:func:`.score.score_tests`);
   significant when p < ``options.score_level``;
3. refits the candidates (``options.refit``: the ``refit_top`` significant ones
   of largest score, or every remaining one) with the caller's ``refit``
   strategy (:mod:`.refit`);
4. accepts a refit when its BIC (:func:`.evaluation.bic`, ``options.noise``)
   falls by more than ``options.bic_threshold`` **and** its held-out χ² falls;
   the accepted one of lowest BIC is added, the others within
   ``bic_threshold`` of it are its ``alternatives``;

(with ``options.refit_rest``, when no refit reaches the noise floor, the
other candidates are refitted too — also when none is significant) and stops
when the current model's held-out residuals are already
consistent with noise alone (``options.noise_floor_z``, :func:`at_noise_floor`:
the round is scored, for the report, but nothing is refitted), when no
candidate is significant (``refit="significant"``), none is accepted, none
remains or ``options.max_effects`` were added.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..._checks import ParameterError
from ..fitting import FitResult
from .effects import Effect
from .evaluation import NOISE_MODES, Evaluation, bic, evaluate
from .score import SCORE_LEVEL, effect_columns, score_tests

#: Which candidates a round refits.
REFIT_MODES = ("significant", "all")


@dataclasses.dataclass(frozen=True)
class SearchOptions:
    """How the search decides.

    Attributes:
        noise: ``"known"`` (channel σ are the noise levels: BIC = χ² + p ln n) or
            ``"estimated"`` (BIC = n ln(χ²/n) + p ln n).
        bic_threshold: a refit must lower the BIC by more than this [-] (> 0):
            10 is strong evidence on the Kass–Raftery scale, 2 positive evidence.
        refit: ``"significant"`` (the ``refit_top`` significant candidates of
            largest score; the search stops when none is significant) or
            ``"all"`` (every remaining candidate, whatever its score).
        refit_top: how many significant candidates are refitted (>= 1).
        one_sided: a candidate whose one-step estimate leaves its range through
            the bound its off value sits on scores 0 (:func:`.score.score_tests`).
        score_level: significance level of the score test [-] (in (0, 1)).
        max_effects: most effects added (>= 0).
        noise_floor_z: a round whose model's held-out χ² is below its quantile
            Φ(``noise_floor_z``) under noise alone refits nothing
            (:func:`at_noise_floor`; ``noise="known"`` only); ``None``: never.
        refit_rest: when none of the round's refits reaches the noise floor, refit
            the remaining candidates too before choosing (needs ``noise_floor_z``).
            The score test is local (strength → 0): a strong effect far from
            linear at its off value — a 5 ms spool lag at 80 Hz, ωτ = 2.5 — can
            score below weaker, wrong candidates and never be refitted otherwise.
    """

    noise: str = "known"
    bic_threshold: float = 10.0
    refit: str = "significant"
    refit_top: int = 2
    one_sided: bool = False
    score_level: float = SCORE_LEVEL
    max_effects: int = 3
    noise_floor_z: float | None = None
    refit_rest: bool = False

    def __post_init__(self):
        owner = "SearchOptions"
        if self.noise not in NOISE_MODES:
            raise ParameterError(f"{owner}(noise={self.noise!r}): expected one of {NOISE_MODES}")
        if self.refit not in REFIT_MODES:
            raise ParameterError(f"{owner}(refit={self.refit!r}): expected one of {REFIT_MODES}")
        if not self.bic_threshold > 0:
            raise ParameterError(f"{owner}(bic_threshold={self.bic_threshold}): must be > 0")
        if not (isinstance(self.refit_top, int) and self.refit_top >= 1):
            raise ParameterError(f"{owner}(refit_top={self.refit_top!r}): must be an integer "
                                 ">= 1")
        if not 0 < self.score_level < 1:
            raise ParameterError(f"{owner}(score_level={self.score_level}): must lie in (0, 1)")
        if not (isinstance(self.max_effects, int) and self.max_effects >= 0):
            raise ParameterError(f"{owner}(max_effects={self.max_effects!r}): must be an "
                                 "integer >= 0")
        if self.noise_floor_z is not None:
            if not self.noise_floor_z > 0:
                raise ParameterError(f"{owner}(noise_floor_z={self.noise_floor_z}): must be "
                                     "> 0 or None")
            if self.noise != "known":
                raise ParameterError(f"{owner}(noise_floor_z={self.noise_floor_z}) needs "
                                     f"noise='known' (got {self.noise!r}): the floor is the "
                                     "stated noise level")
        if self.refit_rest and self.noise_floor_z is None:
            raise ParameterError(f"{owner}(refit_rest=True) needs noise_floor_z: the rest is "
                                 "refitted when no refit reaches the noise floor")


def noise_floor_chi2(n_heldout: int, z: float) -> float:
    """Held-out χ² below which residuals are consistent with noise alone: the
    quantile Φ(z) of the χ² distribution with n degrees of freedom.

    Under a correct model with the stated noise, the χ² of n independent
    held-out residuals has mean n and standard deviation √(2n); the quantile is
    the Wilson–Hilferty approximation n (1 − 2/(9n) + z √(2/(9n)))³ (Johnson,
    Kotz & Balakrishnan, *Continuous Univariate Distributions* vol. 1, §18.5),
    within 0.01 √(2n) of the exact quantile for n ≥ 100 at z = 3."""
    c = 2.0 / (9.0 * n_heldout)
    return n_heldout * (1.0 - c + z * math.sqrt(c)) ** 3


def at_noise_floor(ev: Evaluation, z: float | None) -> bool:
    """True when ``ev``'s held-out χ² is at most :func:`noise_floor_chi2` (``z`` not None)."""
    return z is not None and ev.n_heldout > 0 and \
        ev.chi2_heldout <= noise_floor_chi2(ev.n_heldout, z)


@dataclasses.dataclass
class CandidateRefit:
    """A refitted candidate and how it compares with the current model.

    Attributes:
        effect, fit, model: from the refit strategy (:class:`.refit.Refit`).
        evaluation: misfit of ``model`` (:func:`.evaluation.evaluate`).
        delta_bic: BIC of the refit minus the current model's [-].
        delta_chi2_heldout: held-out χ² of the refit minus the current model's [-].
        set_fit: :attr:`.refit.Refit.set_fit` (read by the next round's score test
            when this candidate is added).
    """

    effect: Effect
    fit: FitResult
    model: object
    evaluation: Evaluation
    delta_bic: float
    delta_chi2_heldout: float
    set_fit: FitResult | None = None


@dataclasses.dataclass
class Round:
    """One round of the search.

    Attributes:
        number: 1, 2, …
        before: evaluation of the current model at the start of the round.
        scores: the score rows of the remaining candidates, largest ``score_scaled`` first.
        significant: names of the significant candidates, in that order.
        refits: name -> :class:`CandidateRefit`, in refit order.
        added: the candidate added this round (``None``: none accepted).
        alternatives: other accepted candidates within ``bic_threshold`` of ``added``.
        at_noise_floor: the model's held-out residuals were consistent with noise
            alone (:func:`at_noise_floor`): nothing was refitted.
        refitted_rest: no refit of the significant candidates reached the noise
            floor, so the others were refitted too (``SearchOptions.refit_rest``).
    """

    number: int
    before: Evaluation
    scores: list
    significant: list
    refits: dict = dataclasses.field(default_factory=dict)
    added: str | None = None
    alternatives: list = dataclasses.field(default_factory=list)
    at_noise_floor: bool = False
    refitted_rest: bool = False


@dataclasses.dataclass
class SearchResult:
    """What the search found.

    Attributes:
        added: names of the effects added, in order.
        rounds: every :class:`Round`.
        model: the final model (the input model when nothing was added).
        fit: the :class:`FitResult` of the last added effect's refit (``None`` if none).
        free: the final free mask over ``pset``.
    """

    added: list
    rounds: list
    model: object
    fit: FitResult | None
    free: np.ndarray


def search(model, pset, free, candidates, channels, masks, n_train, refit,
           options: SearchOptions = SearchOptions(), *, watch=None, fit=None) -> SearchResult:
    """Run the loop (module doc) from the calibrated ``model``.

    Args:
        model: the calibrated baseline, every candidate at its off value.
        pset: the :class:`~hydrajax.workflows.fitting.ParameterSet` of the baseline
            and the library's effects (:func:`.score.full_parameters`).
        free: bool mask over ``pset``: the calibrated parameters.
        candidates: the :class:`~.effects.Effect` s to try (in ``pset``).
        channels, masks: the data; held-out rows carry weight 0 and are True in ``masks``.
        n_train: number of weighted residuals (training rows × columns).
        refit: the refit strategy (:mod:`.refit`).
        options: :class:`SearchOptions`.
        watch: optional ``watch(stage, round)``, called with ``"scored"`` after the
            score tests and ``"refitted"`` after the refits and the choice (progress).
        fit: the calibration's :class:`~hydrajax.workflows.fitting.FitResult` (that gave
            ``model``, on ``channels``): the first round's score test reads its
            Jacobian (:func:`.score.score_tests`), as later rounds read the added
            effect's refit.
    """
    channels = tuple(channels)
    free = np.asarray(free, bool).copy()
    current, current_fit, scored_fit = model, None, fit
    remaining = list(candidates)
    added, rounds = [], []
    say = watch or (lambda stage, rnd: None)
    while remaining and len(rounds) < options.max_effects:
        ev = evaluate(current, channels, masks)
        scores = score_tests(current, pset, free, remaining, channels, n_train,
                             one_sided=options.one_sided, fit=scored_fit)
        scores.sort(key=lambda s: -s["score_scaled"])
        sig = [s for s in scores if s["p_value"] < options.score_level]
        rnd = Round(len(rounds) + 1, ev, scores, [s["effect"] for s in sig],
                    at_noise_floor=at_noise_floor(ev, options.noise_floor_z))
        rounds.append(rnd)
        say("scored", rnd)
        if rnd.at_noise_floor:
            break
        if options.refit == "significant":
            if not sig and not options.refit_rest:
                break
            by_name = {e.name: e for e in remaining}
            todo = [(by_name[s["effect"]], s) for s in sig[:options.refit_top]]
        else:
            rows = {s["effect"]: s for s in scores}
            todo = [(e, rows.get(e.name)) for e in remaining]
        k_now = int(np.sum(free))
        bic_now = bic(ev.chi2_train, k_now, n_train, options.noise)

        def refit_and_compare(todo):
            for r in refit(current, pset, free, todo):
                e2 = evaluate(r.model, channels, masks)
                d_bic = bic(e2.chi2_train, k_now + len(r.effect.parameters), n_train,
                            options.noise) - bic_now
                rnd.refits[r.effect.name] = CandidateRefit(r.effect, r.fit, r.model, e2, d_bic,
                                                           e2.chi2_heldout - ev.chi2_heldout,
                                                           r.set_fit)

        refit_and_compare(todo)
        if options.refit_rest and not any(at_noise_floor(c.evaluation, options.noise_floor_z)
                                          for c in rnd.refits.values()):
            rows = {s["effect"]: s for s in scores}
            rest = [(e, rows.get(e.name)) for e in remaining if e.name not in rnd.refits]
            if rest:
                rnd.refitted_rest = True
                refit_and_compare(rest)
        ok = sorted((c for c in rnd.refits.values()
                     if c.delta_bic < -options.bic_threshold and c.delta_chi2_heldout < 0),
                    key=lambda c: c.delta_bic)
        if ok:
            rnd.added = ok[0].effect.name
            rnd.alternatives = [c.effect.name for c in ok[1:]
                                if c.delta_bic - ok[0].delta_bic < options.bic_threshold]
        say("refitted", rnd)
        if not ok:
            break
        best = ok[0]
        added.append(best.effect.name)
        free[effect_columns(pset, best.effect)] = True
        current, current_fit = best.model, best.fit
        scored_fit = best.set_fit
        remaining = [e for e in remaining if e.name != best.effect.name]
    return SearchResult(added, rounds, current, current_fit, free)
