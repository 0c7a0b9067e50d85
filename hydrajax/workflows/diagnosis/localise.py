"""Where the residuals concentrate in operating space.

For each residual channel and each region (a subset of the samples defined by
the operating point), the share of the channel's residual energy Σr² that lies
in the region is compared with the share of samples in it. A region is
reported when it holds at least ``min_ratio`` times its share of samples, as
"62 % of the P_1 residual energy lies in the 8 % of samples with |x_v| < 3 % of L".
Frequency bands are treated the same way with the residual's periodogram.
"""

from __future__ import annotations

import numpy as np


def region_shares(residual, regions):
    """[(label, energy share, sample share)] of ``residual`` over boolean ``regions``."""
    e = np.asarray(residual, float) ** 2
    total = float(np.sum(e))
    out = []
    for label, sel in regions.items():
        sel = np.asarray(sel, bool)
        if not np.any(sel) or np.all(sel) or total <= 0:
            continue
        out.append((label, float(np.sum(e[sel]) / total), float(np.mean(sel))))
    return out


def band_shares(residual, dt, edges):
    """[(label, energy share, band share of the frequency axis)] from the periodogram."""
    r = np.asarray(residual, float) - np.mean(residual)
    spec = np.abs(np.fft.rfft(r)) ** 2
    f = np.fft.rfftfreq(r.size, dt)
    total = float(np.sum(spec[1:]))
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (f >= lo) & (f < hi)
        sel[0] = False
        if np.any(sel) and total > 0:
            out.append((f"{lo:g}-{hi:g} Hz", float(np.sum(spec[sel]) / total),
                        float(np.sum(sel) / (f.size - 1))))
    return out


def statement(channel, label, energy, samples, unit="samples"):
    return (f"{100 * energy:.0f} % of the {channel} residual energy lies in the "
            f"{100 * samples:.0f} % of {unit} with {label}")


def operating_regions(xv, xp, P1, P2, t, L, PS, PR):
    """Boolean masks of the operating regions of a time series."""
    v = np.gradient(xp, t)
    vmax = max(float(np.max(np.abs(v))), 1e-12)
    pl = P1 - P2
    dp = PS - PR
    span = max(float(np.max(xp) - np.min(xp)), 1e-12)
    mid = 0.5 * (np.max(xp) + np.min(xp))
    return {
        "|x_v| < 3 % of L": np.abs(xv) < 0.03 * L,
        "|x_v| > 30 % of L (valve open)": np.abs(xv) > 0.3 * L,
        "|v_p| < 5 % of its peak (around velocity reversals)": np.abs(v) < 0.05 * vmax,
        "|v_p| > 50 % of its peak (steady motion)": np.abs(v) > 0.5 * vmax,
        "|P_L| > 40 % of P_S - P_R (high load pressure)": np.abs(pl) > 0.4 * dp,
        "x_p in the outer 20 % of the travelled range (stroke ends)":
            np.abs(xp - mid) > 0.3 * span,
    }


def localise_time_series(data, prediction, sigma, rig, *, min_ratio=1.5, top=6):
    """Findings for a time series: a list of dicts, most concentrated first."""
    obs = data.observed
    regions = operating_regions(data.xv, data.xp, data.P1, data.P2, data.t, rig.L, rig.PS,
                                rig.PR)
    findings = []
    dt = float(np.median(np.diff(data.t)))
    nyq = 0.5 / dt
    edges = [0.0, 2.0, 5.0, 10.0, 20.0, nyq + 1e-9]
    edges = sorted({e for e in edges if e <= nyq + 1e-9})
    for k, name in enumerate(("x_p", "P_1", "P_2")):
        r = (np.asarray(prediction)[:, k] - obs[:, k]) / sigma[name]
        for label, e, s in region_shares(r, regions):
            findings.append({"channel": name, "region": label, "energy_share": e,
                             "sample_share": s, "ratio": e / s,
                             "statement": statement(name, label, e, s)})
        for label, e, s in band_shares(r, dt, edges):
            findings.append({"channel": name, "region": f"frequency {label}", "energy_share": e,
                             "sample_share": s, "ratio": e / s,
                             "statement": statement(name, f"frequency {label}", e, s,
                                                    "the frequency axis")})
    findings = [f for f in findings if f["ratio"] >= min_ratio and f["energy_share"] >= 0.2]
    findings.sort(key=lambda f: -f["energy_share"] * np.log(f["ratio"]))
    return findings[:top]
