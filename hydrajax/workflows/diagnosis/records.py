"""Time-series data of a valve–cylinder–load rig and their data channel.

Data: times t [s], spool position (or command) x_v [m], piston position x_p [m]
from mid-stroke, chamber pressures P_1, P_2 [Pa]. The model is driven by the
cubic spline through the x_v samples and starts at rest at the first row's
measured x_p, P_1, P_2; its prediction of (x_p, P_1, P_2) is compared with the
measurements, each divided by its noise level.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..._checks import ParameterError
from ...components.inputs.base import AbstractSignal
from ...components.inputs.cubic_spline import CubicSplineSignal
from ...components.inputs.piecewise_linear import PiecewiseLinearSignal
from ...kernel.fixed_step import fixed_step_states, simulate_fixed_step
from ...kernel.simulate import simulate
from ...kernel.solver import SolverSettings
from ..fitting import Channel, FitParameter
from ..fitting.solve import floats_as_arrays
from .rig import COMMAND_BETWEEN_SAMPLES

#: The channels read from the plant's state, always in a record's channel (NaN and
#: masked where not measured).
CHANNELS = ("x_p", "P_1", "P_2")
#: The :class:`TimeSeries` columns of those channels, in the same order.
STATE_COLUMNS_MEASURED = ("xp", "P1", "P2")
CHANNEL_UNITS = ("m", "Pa", "Pa")
#: The channels read from the plant's outputs, in a record's channel only when it
#: measures them: column -> (channel, plant output, unit). ``Q``: the flow from the
#: valve's A port into chamber 1 (a flow meter in that line); ``F``: the rod force
#: F_hyd − F_f, eq. (2.9) (a load cell between rod and load).
OUTPUT_CHANNELS = {"Q": ("Q", "Q_1", "m^3/s"), "F": ("F", "F", "N")}
#: Every measured column a record may carry.
MEASURED_COLUMNS = STATE_COLUMNS_MEASURED + tuple(OUTPUT_CHANNELS)
#: Measured column -> its channel name (``xp`` -> ``x_p``, ..., ``Q`` -> ``Q``).
CHANNEL_OF_COLUMN = dict(zip(STATE_COLUMNS_MEASURED, CHANNELS)) | {
    c: v[0] for c, v in OUTPUT_CHANNELS.items()}
#: Default sensor noise: σ_x = 1 µm, σ_P = 20 kPa, σ_Q = 1e-6 m³/s (0.06 L/min),
#: σ_F = 10 N (the rig file's ``[noise]`` table sets them per rig).
DEFAULT_SIGMA = {"x_p": 1e-6, "P_1": 2e4, "P_2": 2e4, "Q": 1e-6, "F": 10.0}


#: The command columns a record may carry, with their SI units: the spool position,
#: or the valve current.
COMMAND_UNITS = {"xv": "m", "i": "A"}
COMMAND_COLUMNS = tuple(COMMAND_UNITS)


@dataclasses.dataclass(frozen=True)
class TimeSeries:
    """Measured (or generated) rig data, SI units, rows in time order.

    Attributes:
        t [s]: 1-D array of the sample times.
        xv [m]: the command as spool position, or ``None`` when the record has the
            valve current ``i`` instead.
        xp [m], P1 [Pa], P2 [Pa]: the measured channels, arrays like ``t``; any of
            them may be ``None`` (not measured), but not all of these and ``Q``,
            ``F``. A channel not measured is stored as NaN and masked like a
            clipped sample: no fit, gap or residual count uses it (:attr:`measured`
            lists the others).
        source: where the data came from (file name or generator description).
        truth: for generated data, the hidden effects and strengths (else empty).
        dropped_lines: file lines skipped as dropouts when read (empty or non-finite cells).
        clipped: ``{column: row indices}`` of samples of ``xp``, ``P1``, ``P2`` at a
            transducer's limit (found when read, :func:`~.data.clipped_samples`):
            masked, they carry no weight in any fit or gap.
        i [A]: the command as valve current (``xv`` is then ``None``); the rig's
            ``rated_current`` scales it to a spool position (:meth:`~.rig.Rig.plant`).
        Q [m³/s], F [N]: optional measured flow from the valve's A port into chamber 1
            and rod force (:data:`OUTPUT_CHANNELS`), ``None`` when not measured.
    """

    t: np.ndarray
    xv: np.ndarray | None
    xp: np.ndarray | None
    P1: np.ndarray | None
    P2: np.ndarray | None
    source: str = ""
    truth: dict = dataclasses.field(default_factory=dict)
    dropped_lines: tuple[int, ...] = ()
    clipped: dict = dataclasses.field(default_factory=dict)
    i: np.ndarray | None = None
    Q: np.ndarray | None = None
    F: np.ndarray | None = None
    measured: tuple[str, ...] = dataclasses.field(init=False)

    def __post_init__(self):
        n = np.size(self.t)
        if (self.xv is None) == (self.i is None):
            given = "both" if self.xv is not None else "neither"
            raise ParameterError(f"TimeSeries({self.source}): {given} of the command columns "
                                 "'xv' (spool position) and 'i' (valve current) given; expected "
                                 "exactly one")
        # a channel not measured is None, or all NaN once stored (dataclasses.replace)
        measured = tuple(c for c in MEASURED_COLUMNS if getattr(self, c) is not None
                         and not np.all(np.isnan(np.asarray(getattr(self, c), float))))
        if not measured:
            raise ParameterError(f"TimeSeries({self.source}): none of the measured columns "
                                 f"{list(MEASURED_COLUMNS)} given; expected at least one")
        object.__setattr__(self, "measured", measured)
        for name in ("t", self.command_column) + MEASURED_COLUMNS:
            a = getattr(self, name)
            if a is None and name in OUTPUT_CHANNELS:
                continue  # an output channel not measured has no column
            a = np.full(n, np.nan) if a is None else np.asarray(a, float)
            object.__setattr__(self, name, a)
            if a.ndim != 1 or a.size != n:
                raise ParameterError(f"TimeSeries({self.source}): column {name!r} has shape "
                                     f"{a.shape}; expected ({n},) like t")

    @property
    def command_column(self) -> str:
        """``"xv"`` (spool position [m]) or ``"i"`` (valve current [A])."""
        return "xv" if self.xv is not None else "i"

    @property
    def command_samples(self) -> np.ndarray:
        """The command's samples, in the :data:`COMMAND_UNITS` unit of :attr:`command_column`."""
        return getattr(self, self.command_column)

    @property
    def channel_columns(self) -> tuple[str, ...]:
        """The columns of the record's channel: ``xp, P1, P2``, then the measured ones
        of :data:`OUTPUT_CHANNELS` (``Q``, ``F``)."""
        return STATE_COLUMNS_MEASURED + tuple(c for c in OUTPUT_CHANNELS if c in self.measured)

    @property
    def channels(self) -> tuple[str, ...]:
        """The channel names of :attr:`channel_columns` (``x_p, P_1, P_2``, ``Q``, ``F``)."""
        return tuple(CHANNEL_OF_COLUMN[c] for c in self.channel_columns)

    @property
    def channel_units(self) -> tuple[str, ...]:
        return CHANNEL_UNITS + tuple(OUTPUT_CHANNELS[c][2] for c in self.channel_columns[3:])

    @property
    def plant_outputs(self) -> tuple[str, ...]:
        """The plant outputs of the measured ``Q``, ``F`` channels, in channel order."""
        return tuple(OUTPUT_CHANNELS[c][1] for c in self.channel_columns[3:])

    def valid(self) -> np.ndarray:
        """(n, channels) False at the :attr:`clipped` samples and on every sample of a
        channel not :attr:`measured` (columns :attr:`channel_columns`)."""
        cols = self.channel_columns
        ok = np.ones((np.size(self.t), len(cols)), bool)
        for k, c in enumerate(cols):
            ok[np.asarray(self.clipped.get(c, ()), int), k] = False
            if c not in self.measured:
                ok[:, k] = False
        return ok

    @property
    def observed(self) -> np.ndarray:
        """(n, channels): x_p, P_1, P_2 (NaN in a channel not measured), then the
        measured ``Q``, ``F`` (:attr:`channel_columns`)."""
        return np.stack([getattr(self, c) for c in self.channel_columns], axis=1)

    def command(self, between: str = "spline") -> AbstractSignal:
        """The command through its samples (x_v [m] or i [A]): between them a natural
        cubic spline (``between="spline"``) or linear (``"linear"``, a first-order
        hold; :data:`~.rig.COMMAND_BETWEEN_SAMPLES`)."""
        t = self.t - self.t[0]
        u = self.command_samples
        if between == "spline":
            return CubicSplineSignal.through(t, u)
        if between == "linear":
            return PiecewiseLinearSignal(jnp.asarray(t), jnp.asarray(u))
        raise ParameterError(f"TimeSeries.command(between={between!r}): expected one of "
                             f"{COMMAND_BETWEEN_SAMPLES}")


#: The adaptive reference of :func:`integration_error` (tighter than any fit needs).
REFERENCE_SETTINGS = SolverSettings("tsit5", 1e-9, 1e-11, 400_000)

STATE_COLUMNS = (0, 2, 3)  # x_p, P_1, P_2 in the plant state (x_p, v_p, P_1, P_2, ...)


def integration_error(model, data: TimeSeries, substeps: int, sigma=None) -> dict:
    """max |fixed-step − adaptive reference| / σ per channel at the sample times.

    The fits integrate with RK4 at ``substeps`` steps per sample interval; this
    compares that prediction of ``model`` with :func:`hydrajax.kernel.simulate`
    at :data:`REFERENCE_SETTINGS`. Values well below 1 mean the step count does
    not bias the fit or the gap."""
    sigma = dict(DEFAULT_SIGMA if sigma is None else sigma)
    ts = jnp.asarray(data.t - data.t[0])
    fixed = np.asarray(simulate_fixed_step(model, ts, substeps).states)[:, STATE_COLUMNS]
    ref = simulate(model, ts, REFERENCE_SETTINGS)
    exact = np.asarray(ref.states)[:, STATE_COLUMNS]
    err = np.max(np.abs(fixed - exact), axis=0) / np.asarray([sigma[c] for c in CHANNELS])
    return {c: float(e) if np.isfinite(e) else float("inf") for c, e in zip(CHANNELS, err)}


def step_halving_error(plant, pset, values, data: TimeSeries, substeps: int,
                       sigma=None) -> np.ndarray:
    """Estimated max |RK4 at ``substeps`` − exact| / σ per model and channel.

    The models are ``plant`` with each row of ``values`` written by ``pset`` (a
    :class:`~hydrajax.workflows.fitting.ParameterSet`; ``None`` and one empty row:
    ``plant`` itself). The estimate is Richardson's: RK4's global error falls as
    h⁴, so that of ``substeps`` steps per sample is |y_s − y_2s| · 16/15. On the
    test rig's records it agrees with :func:`integration_error` to a few per cent
    (``benchmarks/NOTES.md``) at a small part of its cost, in one compiled program
    for every step count (:func:`~hydrajax.kernel.fixed_step.fixed_step_states`).
    Shape (models, channels x_p, P_1, P_2); ``inf`` where a solve is not finite."""
    sigma = dict(DEFAULT_SIGMA if sigma is None else sigma)
    scale = jnp.asarray([sigma[c] for c in CHANNELS])
    err = np.asarray(_step_halving(floats_as_arrays(plant), pset, jnp.asarray(values, float),
                                   jnp.asarray(data.t - data.t[0]), jnp.asarray(substeps),
                                   scale))
    return np.where(np.isfinite(err), err, np.inf)


@eqx.filter_jit
def _step_halving(plant, pset, values, ts, substeps, scale):
    cols = jnp.asarray(STATE_COLUMNS)

    def one(theta):
        model = plant if pset is None else pset.insert(plant, theta)
        coarse = fixed_step_states(model, ts, substeps)[:, cols]
        fine = fixed_step_states(model, ts, 2 * substeps)[:, cols]
        return jnp.max(jnp.abs(coarse - fine), axis=0) / scale * (16 / 15)

    return jax.vmap(one)(values)


def heldout_mask(n: int, fraction: float) -> np.ndarray:
    """True on the last ``fraction`` of the rows (the held-out time segment)."""
    if not 0 < fraction < 1:
        raise ParameterError(f"heldout fraction = {fraction}: expected 0 < fraction < 1")
    held = np.zeros(n, bool)
    held[int(round(n * (1 - fraction))):] = True
    return held


#: Samples per multiple-shooting segment (default of ``segment_length``): 4 s at
#: 1 kHz. Shorter segments are not faster on a 2-core CPU: at 4000 rows the first
#: calibration in 1000-, 500- and 250-sample segments took 1.5–3× the
#: single-shooting one (about twice the solver steps for the extra start states,
#: and a larger program to compile), see ``benchmarks/NOTES.md``.
SEGMENT_LENGTH = 4000
#: Most segments of a record: a longer record gets longer segments, so that the
#: fits' dense least-squares algebra (residuals × parameters², the parameters
#: growing by 4 per segment) grows linearly with the record, not with its cube.
MAX_SEGMENTS = 16
#: States fitted at the start of each later segment (columns of ``segment_states``).
SEGMENT_STATES = ("x_p", "v_p", "P_1", "P_2")
_SEGMENT_STATE_COLUMNS = (0, 1, 2, 3)  # in the plant state


def segment_starts(n: int, segment_length: int = SEGMENT_LENGTH) -> np.ndarray:
    """First rows of the multiple-shooting segments of an ``n``-row record.

    K = ⌈(n − 1)/segment_length⌉ segments (at most :data:`MAX_SEGMENTS`, then of
    equal length ⌈(n − 1)/K⌉); segment k covers rows start_k … start_{k+1} (its
    last row is the next one's first). A record of at most ``segment_length`` + 1
    rows is one segment: single shooting."""
    if not (isinstance(segment_length, int) and segment_length >= 2):
        raise ParameterError(f"segment_length = {segment_length!r}: expected an integer >= 2 "
                             "(samples per segment)")
    k = min(max(1, -(-(n - 1) // segment_length)), MAX_SEGMENTS)
    length = -(-(n - 1) // k)
    return np.arange(k) * length


def data_segment_states(data: TimeSeries, starts, plant=None) -> np.ndarray:
    """(K − 1, 4) start values of the later segments' states from the record: measured
    x_p, P_1, P_2 and ẋ_p from a central difference of x_p over ±2 rows.

    A channel the record does not measure (and ẋ_p without x_p) is taken from a
    simulation of ``plant`` over the record (RK4, 8 steps per sample interval),
    or, where that is not finite, from ``plant``'s initial state."""
    rows = np.asarray(starts[1:], int)
    lo, hi = np.maximum(rows - 2, 0), np.minimum(rows + 2, data.t.size - 1)
    v = (data.xp[hi] - data.xp[lo]) / (data.t[hi] - data.t[lo])
    out = np.stack([data.xp[rows], v, data.P1[rows], data.P2[rows]], axis=1).reshape(-1, 4)
    if rows.size and not np.all(np.isfinite(out)):
        if plant is None:
            raise ParameterError(f"data_segment_states({data.source}): the record does not "
                                 f"measure {sorted(set(MEASURED_COLUMNS) - set(data.measured))}; "
                                 "pass the plant whose simulation stands in for them")
        ts = jnp.asarray(data.t[: rows[-1] + 1] - data.t[0])
        y = np.asarray(simulate_fixed_step(plant, ts, 8).states)[rows][:, _SEGMENT_STATE_COLUMNS]
        y0 = np.asarray(plant.initial_state())[list(_SEGMENT_STATE_COLUMNS)]
        y = np.where(np.isfinite(y), y, y0)
        out = np.where(np.isfinite(out), out, y)
    return out


def time_series_channel(data: TimeSeries, substeps: int, sigma=None, heldout_fraction=0.3,
                        segment_length: int = SEGMENT_LENGTH):
    """(channel, held-out mask) for ``data`` by multiple shooting; held-out rows get weight 0.

    The record is cut into segments (:func:`segment_starts`). Segment 0 starts
    from the plant's initial state, segment k ≥ 1 from row k of the plant's
    ``segment_states`` (x_p, ẋ_p, P_1, P_2, fitted like any parameter, see
    :func:`segment_parameters`); the segments are integrated side by side
    (vmapped) with RK4 at ``substeps`` steps per sample interval
    (:func:`hydrajax.kernel.fixed_step.simulate_fixed_step`, checked with
    :func:`integration_error`). The channel's rows are the n samples
    (x_p, P_1, P_2), then one continuity row per segment boundary: the
    mismatch of x_p, P_1, P_2 between a segment's end and the next one's start,
    divided by the same σ as the samples (a jump of one σ costs what one
    sample's misfit of one σ costs). ẋ_p is not measured and has no continuity
    row; the samples determine it.

    The continuity rows count as training residuals (they carry weight also in
    the held-out part, where they chain the segments into a single shooting
    from the last training segment) and every fitted segment state counts as a
    parameter: a fit's residual count n and parameter count p both include
    them (BIC = χ² + p ln n, reduced χ² = χ²/(n − p)). With one segment the
    channel is the single-shooting one.

    Clipped samples (``data.clipped``) are masked: weight 0 and not held out, so
    they count in no fit, no gap and no residual count
    (:func:`~hydrajax.workflows.effect_search.evaluate` counts training elements
    of positive weight only).

    A record that measures the flow ``Q`` or the rod force ``F`` has those
    columns after x_p, P_1, P_2 (:attr:`~TimeSeries.channels`), read from the
    plant's outputs at the samples (``Q_1``, ``F``); their continuity rows have
    weight 0 (an output is no state).

    Returns the channel and the held-out mask (n + K − 1, channels) (True on held-out
    samples; the continuity rows are False)."""
    sigma = dict(DEFAULT_SIGMA if sigma is None else sigma)
    n = data.t.size
    starts = segment_starts(n, segment_length)
    k = starts.size
    length = int(starts[1]) if k > 1 else n - 1
    t = data.t - data.t[0]
    idx = np.minimum(starts[:, None] + np.arange(length + 1)[None, :], n - 1)
    names = data.channels
    missing = [c for c in names if c not in sigma]
    if missing:
        raise ParameterError(f"time_series_channel({data.source}): no noise level for the "
                             f"measured channels {missing}; sigma has {sorted(sigma)}")
    c = len(names)
    held = np.concatenate([heldout_mask(n, heldout_fraction), np.zeros(k - 1, bool)])
    # the continuity rows tie the states; an output channel has none (weight 0 there)
    joins = np.zeros((k - 1, c), bool)
    joins[:, :3] = True
    valid = np.concatenate([data.valid(), joins])
    held2 = np.repeat(held[:, None], c, axis=1) & valid
    obs = np.concatenate([np.where(valid[:n], data.observed, 0.0), np.zeros((k - 1, c))])
    sig = np.broadcast_to(np.asarray([sigma[nm] for nm in names], float), obs.shape).copy()
    ch = Channel(",".join(names), _SegmentedStates(substeps, n, data.plant_outputs),
                 jnp.asarray(t[idx]), obs, sig, (~held2 & valid).astype(float),
                 ",".join(data.channel_units))
    return ch, held2


def segment_parameters(rig, model) -> list:
    """The fitted start states of a segmented record's later segments (module
    :func:`time_series_channel`): ``segment_<k>.<state>`` for k = 1 … K − 1, within
    the stroke (x_p), unbounded (ẋ_p) and within P_R − 5 % … 1.05 P_S (P_1, P_2)."""
    states = model.segment_states
    if states is None:
        return []
    half = 0.5 * rig.stroke
    p_lo, p_hi = rig.PR - 0.05 * (rig.PS - rig.PR), rig.PS * 1.05
    spec = {"x_p": (-0.99 * half, 0.99 * half, "m", 1e-5), "v_p": (None, None, "m/s", 1e-3),
            "P_1": (p_lo, p_hi, "Pa", 1e5), "P_2": (p_lo, p_hi, "Pa", 1e5)}
    return [FitParameter(f"segment_{k + 1}.{nm}", f"segment_states[{k}][{j}]", *spec[nm][:2],
                         "linear", spec[nm][2], spec[nm][3])
            for k in range(np.shape(states)[0]) for j, nm in enumerate(SEGMENT_STATES)]


def with_segment_states(model, states):
    """``model`` with ``segment_states`` set to ``states`` (K − 1, 4)."""
    return eqx.tree_at(lambda m: m.segment_states, model, jnp.asarray(states, float),
                       is_leaf=lambda x: x is None)


def _segment_states_of(model, k):
    s = model.segment_states
    if k == 1:
        return jnp.zeros((0, 4))
    if s is None or np.shape(s) != (k - 1, 4):
        raise ParameterError(f"a record of {k} segments needs the model's segment_states of "
                             f"shape ({k - 1}, 4); got {None if s is None else np.shape(s)}")
    return jnp.asarray(s, float)


class _SegmentedStates(eqx.Module):
    """Simulated (x_p, P_1, P_2, then the plant's ``outputs``) at the n samples, then
    the continuity rows (module :func:`time_series_channel`); non-finite values read
    as 0.

    Differentiated by a custom forward rule: the sensitivities to a segment's
    start state are those of that segment alone (4 directions, every segment
    at once), and those to the other parameters are one Jacobian over the
    model leaves that carry a tangent. Each direction of a Jacobian over all
    parameters (the fits' and the score test's) is then a contraction, not a
    simulation: the cost of a Jacobian grows with the record, not with the
    number of segments times the record."""

    substeps: int = eqx.field(static=True)
    rows: int = eqx.field(static=True)
    #: plant outputs appended as columns (``model.outputs(t, y)[name]`` at the samples)
    outputs: tuple[str, ...] = eqx.field(static=True, default=())

    def __call__(self, model, segment_times):
        # inexact leaves carry tangents; other arrays (e.g. the plant's spool_lag flag)
        # are inputs without tangents; the rest is static
        dyn, rest = eqx.partition(model, eqx.is_inexact_array)
        fixed, static = eqx.partition(rest, eqx.is_array)
        k = segment_times.shape[0]
        flat, treedef = jax.tree_util.tree_flatten_with_path(dyn)
        seg = [i for i, (path, _) in enumerate(flat)
               if getattr(path[-1], "name", None) == "segment_states"]
        leaves = [leaf for _, leaf in flat]
        if k > 1 and not seg:
            raise ParameterError(f"a record of {k} segments needs the model's segment_states "
                                 f"of shape ({k - 1}, 4); got None")
        seg = seg[0] if seg else None

        def states(leaves_, fixed_, times):
            m = eqx.combine(jax.tree_util.tree_unflatten(treedef, leaves_), fixed_, static)
            return _segment_states_run(m, times, self.substeps, k)

        def assemble(ys):
            """(rows, 3): the samples, then the continuity rows; linear in ys."""
            cols = jnp.asarray(STATE_COLUMNS)
            length = ys.shape[1] - 1
            samples = jnp.concatenate([ys[:, :length].reshape(-1, ys.shape[-1]),
                                       ys[-1, length:]], axis=0)[:self.rows][:, cols]
            jumps = ys[:-1, length][:, cols] - ys[1:, 0][:, cols]
            return jnp.concatenate([samples, jumps], axis=0)

        def read_outputs(leaves_, fixed_, ys, times):
            """(rows, outputs): the plant outputs at the samples, then 0 on the
            continuity rows."""
            m = eqx.combine(jax.tree_util.tree_unflatten(treedef, leaves_), fixed_,
                            static).prepared()
            at = jax.vmap(jax.vmap(lambda t_, y_: jnp.stack([m.outputs(t_, y_)[nm]
                                                             for nm in self.outputs])))
            vals = at(times, ys)
            length = ys.shape[1] - 1
            samples = jnp.concatenate([vals[:, :length].reshape(-1, vals.shape[-1]),
                                       vals[-1, length:]], axis=0)[:self.rows]
            return jnp.concatenate([samples, jnp.zeros((k - 1, len(self.outputs)))], axis=0)

        def channel(leaves_, fixed_, ys, times):
            out = assemble(ys)
            if self.outputs:
                out = jnp.concatenate([out, read_outputs(leaves_, fixed_, ys, times)], axis=1)
            return out

        @jax.custom_jvp
        def run(leaves_, fixed_, times):
            return channel(leaves_, fixed_, states(leaves_, fixed_, times)[0], times)

        def rule(primals, tangents):
            leaves_, fixed_, times = primals
            t_leaves, _, _ = tangents
            zero = jax.custom_derivatives.SymbolicZero
            moving = [i for i, t in enumerate(t_leaves) if not isinstance(t, zero) and i != seg]
            if moving:
                sizes = [int(np.size(leaves_[i])) for i in moving]
                v = jnp.concatenate([jnp.ravel(leaves_[i]) for i in moving])

                def of_v(v_):
                    new = list(leaves_)
                    for i, part in zip(moving, jnp.split(v_, np.cumsum(sizes)[:-1])):
                        new[i] = part.reshape(jnp.shape(leaves_[i]))
                    run_ = states(new, fixed_, times)
                    return run_[0], run_

                # the states come with their Jacobian: one simulation, not a second
                # one for the primal
                jac, (ys, y0) = jax.jacfwd(of_v, has_aux=True)(v)
                tv = jnp.concatenate([jnp.ravel(t_leaves[i]) for i in moving])
                t_ys = jac @ tv  # (K, L + 1, 5, nv) @ (nv,)
            else:
                ys, y0 = states(leaves_, fixed_, times)
                t_ys = jnp.zeros_like(ys)
            if seg is not None and not isinstance(t_leaves[seg], zero):
                m = eqx.combine(jax.tree_util.tree_unflatten(treedef, leaves_), fixed_, static)
                local = _segment_sensitivities(m, times, y0, self.substeps)  # (K, L+1, 5, 4)
                t0 = jnp.concatenate([jnp.zeros((1, 4)), t_leaves[seg]], axis=0)
                t_ys = t_ys + jnp.einsum("klsj,kj->kls", local, t0)
            out = assemble(ys)
            t_out = assemble(t_ys)
            if self.outputs:  # the outputs read the states and the model's leaves
                dense = [jnp.zeros_like(leaves_[i]) if isinstance(t, zero) else t
                         for i, t in enumerate(t_leaves)]
                o, t_o = jax.jvp(lambda lv, y_: read_outputs(lv, fixed_, y_, times),
                                 (list(leaves_), ys), (dense, t_ys))
                out, t_out = (jnp.concatenate([out, o], axis=1),
                              jnp.concatenate([t_out, t_o], axis=1))
            ok = jnp.isfinite(out)
            return jnp.where(ok, out, 0.0), jnp.where(ok, t_out, 0.0)

        run.defjvp(rule, symbolic_zeros=True)
        out = run(leaves, fixed, segment_times)
        return jnp.where(jnp.isfinite(out), out, 0.0)


def _segment_start(model, y0):
    return eqx.tree_at(lambda p: (p.initial_position, p.initial_velocity, p.initial_pressures),
                       model, (y0[0], y0[1], y0[2:4]))


def _segment_states_run(model, times, substeps, k):
    """States (K, L + 1, 5) of every segment and their start states (K, 4)."""
    first = model.initial_state()[jnp.asarray(_SEGMENT_STATE_COLUMNS)]
    y0 = jnp.concatenate([first[None, :], _segment_states_of(model, k)], axis=0)
    ys = jax.vmap(lambda y, ts: simulate_fixed_step(_segment_start(model, y), ts,
                                                    substeps).states)(y0, times)
    return ys, y0


def _segment_sensitivities(model, times, y0, substeps):
    """∂(states of segment k)/∂(its start state), (K, L + 1, 5, 4), every segment at once."""
    def one(y, ts):
        return jax.jacfwd(lambda y_: simulate_fixed_step(_segment_start(model, y_), ts,
                                                         substeps).states)(y)
    return jax.vmap(one)(y0, times)
