"""Operating points, linearisation by autodiff, poles and frequency responses.

For a system y' = f(t, y; u) with an input u (any scalar parameter, by path:
a valve's constant command ``elements.valve.command.value``, a source pressure
``sources.supply.pressure``) and an output z = g(t, y; u) (a state or an output
by name), the linearisation about (y*, u*) is

    δy' = A δy + B δu,   δz = C δy + D δu,
    A = ∂f/∂y, B = ∂f/∂u, C = ∂g/∂y, D = ∂g/∂u

(forward-mode Jacobians of the system's own right-hand side), with frequency
response H(jω) = C (jωI − A)⁻¹ B + D. An operating point is a given state or
an equilibrium f(y*) = 0 found by an optimistix Newton root find over the
states named ``free`` (the others held at their given values: a piston
position is an integrator and has no equilibrium of its own).
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from ...components.inputs.base import AbstractSignal
from ...components.inputs.constant import Constant
from ...systems.base import AbstractSystem
from .paths import get_path, set_path


class OperatingPointError(RuntimeError):
    """The equilibrium search did not converge."""


def _output(system, name: str):
    names = list(system.state_names)
    if name in names:
        i = names.index(name)
        return lambda t, y: y[i]
    return lambda t, y: system.outputs(t, y)[name]


def equilibrium(system: AbstractSystem, guess=None, *, free=None, t: float = 0.0,
                rtol: float = 1e-10, atol: float = 1e-10, max_steps: int = 100):
    """y* with f(t, y*)[free] = 0, the other states held at ``guess`` (default: the
    initial state). ``free``: state names (default: all). Solved in the states
    scaled by ``system.state_scale()`` with Newton; raises
    :class:`OperatingPointError` naming the residual when it fails."""
    y0 = jnp.asarray(system.initial_state() if guess is None else guess, float)
    names = list(system.state_names)
    free = names if free is None else list(free)
    unknown = [n for n in free if n not in names]
    if unknown:
        raise KeyError(f"free states {unknown} are not states of the system ({names})")
    idx = jnp.asarray([names.index(n) for n in free])
    scale = system.state_scale()

    def residual(z, _):
        y = y0.at[idx].set(z * scale[idx])
        return system.vector_field(t, y)[idx] / scale[idx]

    sol = optx.root_find(residual, optx.Newton(rtol=rtol, atol=atol), y0[idx] / scale[idx],
                         max_steps=max_steps, throw=False)
    y = y0.at[idx].set(sol.value * scale[idx])
    r = np.asarray(residual(sol.value, None))
    if sol.result != optx.RESULTS.successful or not np.all(np.isfinite(r)):
        worst = names[int(idx[int(np.nanargmax(np.abs(r)))])] if np.any(np.isfinite(r)) else "?"
        raise OperatingPointError(
            f"no equilibrium found for the states {free} (largest scaled residual "
            f"{np.nanmax(np.abs(r)):.3g} in {worst!r}); give another guess, or hold "
            "an integrating state (a position) fixed by leaving it out of free")
    return y


@dataclasses.dataclass(frozen=True)
class LinearModel:
    """δy' = A δy + B δu, δz = C δy + D δu about ``state`` (SI units).

    Attributes:
        A, B, C, D: arrays of shapes (n, n), (n,), (n,), ().
        state_names: the order of δy.
        input: the input's path; output: the output's name.
        state: the operating point y*.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float
    state_names: tuple[str, ...]
    input: str
    output: str
    state: np.ndarray

    @property
    def poles(self) -> np.ndarray:
        """Eigenvalues of A [1/s], sorted by |λ|."""
        lam = np.linalg.eigvals(self.A)
        return lam[np.argsort(np.abs(lam))]

    def modes(self) -> list[dict]:
        """Each oscillatory pole pair (Im λ > 0) and real pole: natural frequency
        ω_n = |λ| [rad/s] and damping ratio ζ = −Re λ/|λ| [-]."""
        out = []
        for lam in self.poles:
            if lam.imag < 0:
                continue
            w = abs(lam)
            out.append({"pole": lam, "natural_frequency": w,
                        "damping_ratio": -lam.real / w if w > 0 else 1.0})
        return out

    def frequency_response(self, frequencies_hz) -> np.ndarray:
        """H(j 2π f) = C (j 2π f I − A)⁻¹ B + D for each f [Hz] (complex,
        [output unit]/[input unit])."""
        f = np.atleast_1d(np.asarray(frequencies_hz, float))
        return np.asarray(_frequency_response_compiled(self.A, self.B, self.C, self.D, f))


def _input_setter(system, input: str, t):
    """(u0, f(u) -> the system with input u): a scalar parameter, or a signal
    (a valve's command) replaced by a constant at its value at t."""
    leaf = get_path(system, input)
    if isinstance(leaf, AbstractSignal):
        return jnp.asarray(leaf(t), float), lambda u: set_path(system, input, Constant(u))
    u0 = jnp.asarray(leaf, float)
    if u0.ndim != 0:
        raise ValueError(f"input {input!r} is not a scalar parameter or a signal "
                         f"(shape {u0.shape})")
    return u0, lambda u: set_path(system, input, u)


def jacobians(system: AbstractSystem, input: str, output: str, state, t=0.0):
    """(A, B, C, D) as JAX arrays (traceable: usable inside ``jit``/``vmap``)."""
    u0, with_input = _input_setter(system, input, t)

    def f(y, u):
        return with_input(u).vector_field(t, y)

    def g(y, u):
        return _output(with_input(u), output)(t, y)

    a, b = jax.jacfwd(f, argnums=(0, 1))(state, u0)
    c, d = jax.jacfwd(g, argnums=(0, 1))(state, u0)
    return a, b, c, d


#: One compiled program per structure (eager autodiff dispatches every small op).
_jacobians_compiled = eqx.filter_jit(jacobians)


def frequency_response_of(a, b, c, d, frequencies_hz):
    """H(j2πf) = C (j2πf I − A)⁻¹ B + D for each f [Hz] (traceable, complex)."""
    n = a.shape[0]
    eye = jnp.eye(n)
    f = jnp.atleast_1d(jnp.asarray(frequencies_hz, float))

    def one(fk):
        return c @ jnp.linalg.solve(2j * jnp.pi * fk * eye - a, b.astype(complex)) + d

    return jax.vmap(one)(f)


_frequency_response_compiled = jax.jit(frequency_response_of)


def linearise(system: AbstractSystem, input: str, output: str, state=None,
              t: float = 0.0) -> LinearModel:
    """The :class:`LinearModel` of ``system`` from the input at path ``input`` to
    the state or output named ``output``, about ``state`` (default: the initial
    state; see :func:`equilibrium`). The input is a scalar parameter (a pump's
    speed, a source's pressure), or a signal (a valve's command: the input is
    its value, held at its value at t)."""
    y = jnp.asarray(system.initial_state() if state is None else state, float)
    names = list(system.state_names)
    outputs = list(eqx.filter_eval_shape(system.outputs, t, y))  # names only, nothing computed
    if output not in names and output not in outputs:
        raise KeyError(f"output {output!r}: expected a state ({', '.join(names)}) or an "
                       f"output ({', '.join(outputs)})")
    a, b, c, d = _jacobians_compiled(system, input, output, y, t)
    return LinearModel(np.asarray(a), np.asarray(b), np.asarray(c), float(d),
                       tuple(names), input, output, np.asarray(y))
