"""Diagnosis of valve–cylinder–load time series (the ``hydrajax diagnose DATA.csv`` path)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ...io.logger_files import is_logger_file
from ..effect_search import predictions
from ..fitting import FitParameter, FitSettings, ParameterSet
from .data import (
    COLUMN_UNITS,
    RigFile,
    read_rig_file,
    read_time_series,
    with_clipping_masked,
)
from .effects import system_effects
from .generator import hydraulic_frequency
from .localise import localise_time_series
from .rig import CALIBRATION_PARAMETERS
from .records import (
    DEFAULT_SIGMA,
    SEGMENT_LENGTH,
    data_segment_states,
    integration_error,
    segment_parameters,
    segment_starts,
    step_halving_error,
    time_series_channel,
    with_segment_states,
)
from .workflow import HUBER_THRESHOLD, diagnose

#: RK4 steps per sample interval that the automatic choice tries, in this order,
#: from the stability floor (:func:`stable_substeps`) up (:func:`chosen_substeps`).
#: Powers of two: the step count is static in the compiled fits, so that few
#: counts let the records of a rig share programs (on the 250 Hz test records the
#: floor is 5 and the choice 8, the former fixed default). A traced count would
#: share one program, but a warm diagnosis of the 250 Hz record at 8 steps took
#: 16.1 s with it against 10.0 s (``benchmarks/NOTES.md``).
SUBSTEP_LADDER = (1, 2, 4, 8, 16, 32, 64)
#: Strength of each candidate in the step-count check, in its typical scales (4:
#: the detection benchmarks' Coulomb friction, 200 N = 4 % of the test rig's stall
#: force, the strength whose velocity layer needs the most steps).
CHECK_STRENGTH = 4.0
#: The report warns when a model's integration error exceeds this (in σ) and
#: :data:`INTEGRATION_SHARE` of that model's held-out gap.
INTEGRATION_TOLERANCE = 0.25
#: An integration error under this share of a model's misfit leaves its scores
#: and ranking unchanged (a calibrated baseline that has absorbed a deadzone
#: into a stiff β may sit far from the noise floor and need more steps than the
#: final model).
INTEGRATION_SHARE = 0.1
DEFAULT_FIT = FitSettings(rtol=1e-6, atol=1e-8, max_steps=100, covariance="sigma")
#: The initial state of a record's plant: name -> (plant path, unit).
INITIAL_STATE = {"x_p": ("initial_position", "m"), "v_p": ("initial_velocity", "m/s"),
                 "P_1": ("initial_pressures[0]", "Pa"), "P_2": ("initial_pressures[1]", "Pa")}
#: What the gaps of a time-series diagnosis measure.
GAP_UNIT = ("noise-normalised rms over the measured channels (x_p, P_1, P_2, Q, F) on the "
            "held-out segment (1 = noise floor)")


def baseline_parameters(rig, plant, command_column: str = "xv"):
    """The rig's calibration parameters as :class:`FitParameter` (within ×/÷ 10 of the
    rig value): :meth:`~.rig.Rig.calibration_names` of a record commanded by
    ``command_column``, then the initial state and the segment start states."""
    out = []
    for name in rig.calibration_names(command_column):
        path, unit = CALIBRATION_PARAMETERS[name]
        v = float(ParameterSet.resolve(plant, [FitParameter(name, path)]).read(plant)[0])
        if v > 0:
            out.append(FitParameter(name, path, v / 10, v * 10, "linear", unit, v))
        else:  # e.g. no damping known: fit from a small positive value
            typ = {"load.b": 100.0 * rig.m, "load.k": 1e3}.get(name, 1.0)
            out.append(FitParameter(name, path, 0.0, 100 * typ, "linear", unit, typ))
    # the initial state is not known exactly (an unknown pressure offset in a
    # closed chamber integrates into a position drift): fit it too
    half = 0.5 * rig.stroke
    path, unit = INITIAL_STATE["x_p"]
    out.append(FitParameter("initial.x_p", path, -0.99 * half, 0.99 * half, "linear", unit,
                            1e-5))
    for nm in ("P_1", "P_2"):
        path, unit = INITIAL_STATE[nm]
        out.append(FitParameter(f"initial.{nm}", path, rig.PR - 0.05 * (rig.PS - rig.PR),
                                rig.PS * 1.05, "linear", unit, 1e5))
    # the start states of a segmented record's later segments (multiple shooting)
    return out + segment_parameters(rig, plant)


#: Rows averaged for the initial state of a record (at rest).
INITIAL_ROWS = 8


def plant_for(rig, data):
    """The rig's baseline plant driven by the data's command (x_v, or the current i
    scaled by L/i_rated; a spline through the samples, or linear between them:
    ``rig.command_between_samples``), starting at rest at the mean of the first
    :data:`INITIAL_ROWS` rows' x_p, P_1, P_2 (what ``predict`` uses).

    A channel the record does not measure starts at rest too: x_p at mid-stroke,
    a missing pressure from the force balance A_1 P_1 − A_2 P_2 = k x_p with the
    other, both from that balance with P_1 + P_2 = P_S + P_R. The calibration
    fits the initial state (:func:`baseline_parameters`), so these are start values."""
    n = min(INITIAL_ROWS, data.t.size)
    first = {c: float(np.mean(getattr(data, c)[:n])) for c in data.measured}
    x = first.get("xp", 0.0)
    force = rig.k * x
    if "P1" in first and "P2" not in first:
        first["P2"] = (rig.A1 * first["P1"] - force) / rig.A2
    elif "P2" in first and "P1" not in first:
        first["P1"] = (rig.A2 * first["P2"] + force) / rig.A1
    elif "P1" not in first:
        first["P1"] = (force + rig.A2 * (rig.PS + rig.PR)) / (rig.A1 + rig.A2)
        first["P2"] = rig.PS + rig.PR - first["P1"]
    return rig.plant(data.command(rig.command_between_samples), initial_position=x,
                     initial_pressures=(first["P1"], first["P2"]),
                     command_gain=rig.command_gain(data.command_column))


def start_plant(rig, data, segment_length: int = SEGMENT_LENGTH):
    """:func:`plant_for`, with parameters on a zero lower bound moved strictly inside
    (the start of the calibration), and the later segments' start states of a
    record of several segments (:func:`~.records.segment_starts`) read from the
    record (:func:`~.records.data_segment_states`)."""
    plant = plant_for(rig, data)
    starts = segment_starts(data.t.size, segment_length)
    if starts.size > 1:
        plant = with_segment_states(plant, data_segment_states(data, starts, plant))
    for p in baseline_parameters(rig, plant, data.command_column):
        if p.lower == 0.0:  # start strictly inside the bounds
            plant = ParameterSet.resolve(plant, [p]).insert(plant, np.asarray([0.01 * p.typical_value]))
    return plant


def stable_substeps(data, rig) -> int:
    """Fewest RK4 steps per sample that keep ω_h h ≤ 0.5.

    ω_h is the rig's hydraulic natural frequency at mid-stroke and h the step;
    RK4 is stable to ω h ≈ 2.8 on an undamped mode, and at 0.5 its phase
    error per step, (ω h)⁵/120, is 3e-4 rad."""
    dt = float(np.max(np.diff(data.t))) if data.t.size > 1 else 0.0
    omega = 2 * math.pi * hydraulic_frequency(rig)
    return max(1, math.ceil(omega * dt / 0.5))


def chosen_substeps(plant, data, rig, effects, sigma=None) -> tuple[int, dict]:
    """RK4 steps per sample for the fits, from the measured integration error.

    The first step count of :data:`SUBSTEP_LADDER` (from :func:`stable_substeps`)
    at which the start ``plant`` and each of ``effects`` switched on alone, every
    parameter at its off value plus :data:`CHECK_STRENGTH` typical scales (a shape
    parameter at its start value), inside its bounds (``EffectParameter.clip_start``), and in the form its refit
    integrates (``Effect.refit_variant``: the spool lag as a state), predict the record within
    :data:`INTEGRATION_TOLERANCE` σ of the exact solution on every channel
    (estimated by step halving: :func:`~.records.step_halving_error`). The last
    of the ladder when none does (the report's check then tells).

    Returns the step count and the check: ``{"substeps", "tolerance", "strength",
    "tried": {steps: worst σ}, "worst": {model: σ at the chosen count}}``."""
    params = [p.fit_parameter(e.name) for e in effects for p in e.parameters]
    pset = ParameterSet.resolve(plant, params) if params else None
    off = pset.read(plant) if params else np.zeros(0)
    # the models the fits integrate: an effect with a refit variant (the spool lag
    # as a state) is refitted, and so checked, in that form, on its own
    # (a variant has the start plant's structure: the same compiled check)
    shared, rows, alone, variants, j = ["baseline"], [off], [], [], 0
    for e in effects:
        values = [p.clip_start(p.off + CHECK_STRENGTH * p.typical if p.score else p.start)
                  for p in e.parameters]
        row = off.copy()
        row[j:j + len(values)] = values
        if e.refit_variant is None:
            shared.append(e.name)
            rows.append(row)
        else:
            alone.append(e.name)
            variants.append((e.refit_variant(e.with_values(plant, values)), pset, row[None]))
        j += len(values)
    batches = [(plant, pset, np.stack(rows))] + variants
    n, tried, worst = _fewest_substeps(batches, data, sigma, stable_substeps(data, rig))
    return n, {"substeps": n, "tolerance": INTEGRATION_TOLERANCE, "strength": CHECK_STRENGTH,
               "tried": tried, "worst": dict(zip(shared + alone, map(float, worst)))}


def _fewest_substeps(batches, data, sigma, floor):
    """The first count of :data:`SUBSTEP_LADDER` from ``floor`` whose step-halving
    error is within :data:`INTEGRATION_TOLERANCE` for every model (else the last),
    the worst error per count tried, and the worst per model at the count.
    ``batches``: ``(plant, pset, values)`` of :func:`~.records.step_halving_error`."""
    ladder = [n for n in SUBSTEP_LADDER if n >= floor] or [floor]
    tried = {}
    for n in ladder:
        worst = np.concatenate([np.max(step_halving_error(m, ps, v, data, n, sigma), axis=1)
                                for m, ps, v in batches])
        tried[n] = float(np.max(worst))
        if tried[n] <= INTEGRATION_TOLERANCE:
            break
    return n, tried, worst


def diagnose_time_series(data, rig, *, effects=None, sigma=None, heldout_fraction=0.3,
                         substeps: int | None = None, segment_length: int = SEGMENT_LENGTH,
                         fit_settings: FitSettings = DEFAULT_FIT, refit_top=2, max_effects=3,
                         robust: float | None = None, log=None):
    """Find the missing effect(s) in ``data`` (a :class:`TimeSeries`) of ``rig``.

    Args:
        effects: candidate names (default: the whole system library).
        sigma: noise levels ``{"x_p": m, "P_1": Pa, "P_2": Pa, "Q": m^3/s, "F": N}``;
            a channel not given has its :data:`~.records.DEFAULT_SIGMA` (1 µm,
            20 kPa, 1e-6 m³/s, 10 N).
        heldout_fraction: the last part of the record used only to confirm a choice.
        substeps: RK4 steps per sample interval of every simulation in the fits
            (default: :func:`chosen_substeps`; when the fitted models' integration
            error then fails the check below, the diagnosis is rerun at the count
            their own step halving asks for). The report's ``integration_error``
            compares the baseline and final predictions with a tight adaptive
            solve (max over samples, in σ); above ``INTEGRATION_TOLERANCE`` and
            ``INTEGRATION_SHARE`` of the model's gap a line in ``warnings`` asks
            for more steps.
        segment_length: samples per multiple-shooting segment (default
            :data:`~.records.SEGMENT_LENGTH`; :func:`~.records.segment_starts`):
            each later segment's start state is fitted with the parameters, and
            continuity rows tie the segments together
            (:func:`~.records.time_series_channel`). A record of at most
            ``segment_length`` + 1 rows is fitted by single shooting.
        robust: Huber threshold c in robust standard deviations (``None``: plain
            least squares; :data:`~.workflow.HUBER_THRESHOLD` is the CLI's
            ``--robust``): samples whose baseline residual exceeds c times the
            robust scale are down-weighted (:func:`~.workflow.diagnose`); the
            report's ``robust`` lists them per channel.

    Returns the report of :func:`hydrajax.workflows.diagnosis.workflow.diagnose`
    plus ``prediction`` callables for plotting, ``substeps`` and, when they were
    chosen here, ``substep_check`` (:func:`chosen_substeps`, with ``rerun_from``
    when the first diagnosis was rerun at more steps)."""
    sigma = {**DEFAULT_SIGMA, **(sigma or {})}
    plant = start_plant(rig, data, segment_length)
    cands = system_effects(rig, effects)
    say = log or (lambda *a: None)
    args = (data, rig, plant, cands, sigma, heldout_fraction, segment_length, fit_settings,
            refit_top, max_effects, robust, log)
    if substeps is not None:
        return _diagnose_at(substeps, *args)
    substeps, check = chosen_substeps(plant, data, rig, cands, sigma)
    say(f"RK4 steps per sample: {substeps} (step halving: up to "
        f"{check['tried'][substeps]:.2g} sigma from the exact solution with each candidate "
        f"at {CHECK_STRENGTH:g} typical scales)")
    rep = _diagnose_at(substeps, *args)
    if rep["integration_warnings"]:
        # a fitted model is less smooth than the check's (e.g. a stronger friction):
        # rerun at the count that the fitted models' own step halving asks for
        fitted = [rep["models"][k] for k in ("baseline", "final")]
        more, _, _ = _fewest_substeps([(m, None, np.zeros((1, 0))) for m in fitted], data,
                                      sigma, substeps + 1)
        say(f"the fits at {substeps} RK4 steps per sample are not accurate enough "
            f"({rep['integration_warnings'][0]}); rerunning at {more}, what the fitted "
            "models' step halving asks for")
        check["rerun_from"] = substeps
        rep = _diagnose_at(more, *args)
    rep["substep_check"] = check
    return rep


def _diagnose_at(substeps, data, rig, plant, cands, sigma, heldout_fraction, segment_length,
                 fit_settings, refit_top, max_effects, robust, log):
    channel, held = time_series_channel(data, substeps, sigma, heldout_fraction,
                                        segment_length)
    # the samples' and the continuity rows' residuals (masked samples have weight 0)
    n_train = int(np.sum(~held & (np.asarray(channel.weight) > 0)))
    n = data.t.size
    valid = data.valid()

    def locate(model):
        pred = np.asarray(predictions(model, (channel,))[0])[:n]
        # a masked (clipped or not measured) sample adds no residual: its observation
        # is the prediction; the regions see the commanded spool position
        obs = np.where(valid, data.observed, pred)
        xv = float(np.asarray(model.command_gain)) * data.command_samples
        seen = dataclasses.replace(data, xv=xv, i=None, xp=obs[:, 0], P1=obs[:, 1],
                                   P2=obs[:, 2])
        return localise_time_series(seen, pred, sigma, rig)

    # the whole library rides along (held off) so that every candidate set shares
    # one compiled fit
    rep = diagnose(plant, baseline_parameters(rig, plant, data.command_column), cands, [channel], [held],
                   fit_settings, n_train, library=system_effects(rig), refit_top=refit_top,
                   max_effects=max_effects, locate=locate, log=log, robust=robust,
                   identify=rig.calibration_names(data.command_column))
    rep["channel"] = rep.pop("channels")[0]  # with the robust σ when down-weighted
    rep["heldout"] = held[:n]  # the samples' rows (the continuity rows follow in the channel)
    rep["measured"] = list(data.measured)
    rep["command"] = data.command_column
    rep["substeps"] = substeps
    rep["segments"] = int(held.shape[0] - n + 1)
    rep["integration_error"] = {k: integration_error(m, data, substeps, sigma)
                                for k, m in rep["models"].items()}
    rep["integration_warnings"] = []
    for k, gap in (("baseline", rep["gap_before"]), ("final", rep["gap_after"])):
        worst = max(rep["integration_error"][k].values())
        if not worst <= max(INTEGRATION_TOLERANCE, INTEGRATION_SHARE * gap):
            distance = (f"is up to {worst:.3g} sigma from" if np.isfinite(worst) else
                        "diverged (non-finite values) where it should follow")
            rep["integration_warnings"].append(
                f"the {k} model's fixed-step prediction {distance} a tight adaptive solve "
                f"(held-out gap {gap:.3g} sigma, substeps = {substeps}): rerun with more "
                "substeps")
    rep.setdefault("warnings", []).extend(rep["integration_warnings"])
    return rep


def diagnose_record_file(data_path, rig_path, *, effects=None, substeps: int | None = None,
                         segment_length: int | None = None, drop_bad_rows: bool = False,
                         robust: bool = False, log=None) -> dict:
    """:func:`diagnose_time_series` on the record ``data_path`` (a CSV of ``t``, the command
    ``xv`` or ``i`` and some of ``xp, P1, P2``, or a ``.mat``/HDF5/TDMS file through the rig file's ``[channels]``;
    :func:`~.data.read_time_series`) of the rig in ``rig_path``
    (:func:`~.data.read_rig`).

    ``segment_length``: samples per multiple-shooting segment (``None``:
    :data:`~.records.SEGMENT_LENGTH`). ``drop_bad_rows``: skip rows with empty or non-finite cells instead of refusing
    the file; the report's ``dropped_rows`` counts them and lists their lines
    (sample numbers in a logger file). Clipped transducer samples are masked
    (:func:`~.data.with_clipping_masked`), logged and listed in ``clipped``.
    ``robust``: down-weight outlying samples (Huber at
    :data:`~.workflow.HUBER_THRESHOLD` robust standard deviations; report ``robust``).

    Returns the report plus ``record`` (the :class:`~.records.TimeSeries` read) and
    ``rig`` (the :class:`~.rig.Rig`). ``rig_path`` may also be a rig file already read
    (a :class:`~.data.RigFile`, e.g. a circuit read as a rig:
    :func:`~.rig_circuit.rig_file_of_netlist`)."""
    rig_file = rig_path if isinstance(rig_path, RigFile) else read_rig_file(rig_path)
    rig = rig_file.rig()
    data = with_clipping_masked(read_time_series(data_path, rig, channels=rig_file.channels,
                                                 drop_bad_rows=drop_bad_rows))
    if data.dropped_lines and log is not None:
        shown = ", ".join(map(str, data.dropped_lines[:10]))
        what = "samples" if is_logger_file(data_path) else "lines"
        log(f"dropped {len(data.dropped_lines)} rows with empty or non-finite cells "
            f"({what} {shown}{', …' if len(data.dropped_lines) > 10 else ''})")
    for c, rows in data.clipped.items():
        if log is not None:
            log(f"{c}: {len(rows)} samples at the transducer's limit "
                f"{float(getattr(data, c)[rows[0]]):.6g} {COLUMN_UNITS[c]} "
                f"(clipped; rows {_spans(rows)} from 0) masked: no fit or gap uses them")
    rep = diagnose_time_series(data, rig, effects=effects, substeps=substeps,
                               sigma=rig_file.noise.sigma(),
                               segment_length=SEGMENT_LENGTH if segment_length is None
                               else segment_length,
                               robust=HUBER_THRESHOLD if robust else None, log=log)
    rep.update(record=data, rig=rig,
               dropped_rows={"count": len(data.dropped_lines), "lines": list(data.dropped_lines)},
               clipped={c: {"count": len(rows), "value": float(getattr(data, c)[rows[0]]),
                            "rows": list(rows)} for c, rows in data.clipped.items()})
    return rep


def _spans(rows, shown: int = 4) -> str:
    """``"40-51, 90-95"``: consecutive row indices as spans (the first ``shown``)."""
    spans, start = [], rows[0]
    for a, b in zip(rows, list(rows[1:]) + [None]):
        if b != a + 1:
            spans.append(f"{start}-{a}" if a != start else f"{a}")
            start = b
    return ", ".join(spans[:shown]) + (", …" if len(spans) > shown else "")
