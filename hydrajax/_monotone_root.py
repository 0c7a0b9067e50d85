"""Root of a decreasing scalar function on a bracket, differentiable by the
implicit function theorem (``jax.lax.custom_root``)."""

import jax
import jax.numpy as jnp


def decreasing_root(g, lower, upper, xtol, guess=None, max_iterations=100):
    """p in [lower, upper] with g(p) = 0 for a strictly decreasing g.

    Safeguarded Newton from ``guess`` (default: the bracket's midpoint): a Newton
    step is taken when it stays inside the current bracket, a bisection step
    otherwise. If g has no zero in the bracket the nearer end is returned
    (g(lower) < 0 → lower, g(upper) > 0 → upper): for the incompressible valve
    model this is the saturated load pressure |P_L| = P_S − P_R. Converged when
    the last step or the bracket is shorter than ``xtol``, or g is exactly 0;
    ``max_iterations`` bounds the loop. (Stopping on the bracket alone is not
    enough: Newton converging from one side never moves the far end, and under
    ``vmap`` every lane would wait for the slowest.)

    Derivatives with respect to values closed over by ``g`` follow from
    dp = −(∂g/∂θ)/(∂g/∂p) at the root.
    """
    start = 0.5 * (lower + upper) if guess is None else jnp.clip(guess, lower, upper)

    def solve(fn, p0):
        return bracketed_newton(fn, lower, upper, xtol, p0, max_iterations)[0]

    def tangent_solve(fn, y):
        return y / fn(1.0)

    return jax.lax.custom_root(g, jnp.asarray(start, float), solve, tangent_solve)


def bracketed_newton(fn, lower, upper, xtol, p0, max_iterations):
    """The iteration of :func:`decreasing_root`: ``(root, iterations)``."""
    g_lo, g_hi = fn(lower), fn(upper)

    inside = (g_lo > 0) & (g_hi < 0)  # else the answer is an end: no iterations

    # The stopping test reads only the carry: re-evaluating g(p) in ``cond`` can
    # round differently from the same g(p) in ``body`` (they are compiled
    # separately), and under ``vmap`` a lane whose two copies disagreed ran to
    # ``max_iterations`` at every evaluation (and with it every lane).
    def cond(carry):
        _, _, _, it, converged = carry
        return inside & ~converged & (it < max_iterations)

    def body(carry):
        lo, hi, p, it, _ = carry
        gp, dg = jax.value_and_grad(fn)(p)
        lo = jnp.where(gp > 0, p, lo)
        hi = jnp.where(gp > 0, hi, p)
        newton = p - gp / jnp.where(dg < 0, dg, -1.0)
        ok = (dg < 0) & (newton >= lo) & (newton <= hi) & jnp.isfinite(newton)
        p_next = jnp.where(gp == 0, p, jnp.where(ok, newton, 0.5 * (lo + hi)))
        converged = (gp == 0) | (jnp.abs(p_next - p) <= xtol) | (hi - lo <= xtol)
        return lo, hi, p_next, it + 1, converged

    init = (lower, upper, p0, jnp.zeros((), jnp.int32), upper - lower <= xtol)
    _, _, root, iterations, _ = jax.lax.while_loop(cond, body, init)
    root = jnp.where(g_lo <= 0, lower, root)
    return jnp.where(g_hi >= 0, upper, root), iterations
