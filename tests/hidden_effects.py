"""Shared rig, excitations and helpers of the time-series diagnosis tests.

Seeds are noise realisations of one excitation (``generate_seeds``: the rig is
simulated once per case and every diagnosis of a test process reuses one
compiled program per model structure and record length, so the cases of one
excitation live in one file). Strengths are the nominal ones of
``benchmarks/detection_power.py``, stated per case; noise σ_x = 1 µm,
σ_P = 20 kPa."""

from hydrajax.workflows.diagnosis import Rig, diagnose_time_series
from hydrajax.workflows.diagnosis.generator import generate_seeds

RIG = Rig(PS=1e7, PR=0.0, alpha=2e-5, L=1e-3, A1=5e-4, A2=5e-4, V10=7e-5, V20=7e-5,
          stroke=0.2, beta=1e9, m=20.0, b=2000.0)
#: Seeds of the default suite; the ``expensive`` tests run ``TEN_SEEDS``.
SEEDS = (0, 1, 2)
TEN_SEEDS = tuple(range(10))
#: (kind, duration [s], sampling rate [Hz])
MULTISINE = ("multisine", 0.8, 250.0)
RESONANCE = ("resonance", 0.5, 800.0)

RIG_TOML = """
[supply]
PS = 1e7
PR = 0.0
[valve]
alpha = 2e-5
L = 1e-3
[cylinder]
A1 = 5e-4
A2 = 5e-4
V10 = 7e-5
V20 = 7e-5
stroke = 0.2
beta = 1e9
[load]
m = 20.0
b = 2000.0
k = 0.0
"""


def diagnose_seeds(hidden, excitation, candidates, seeds=SEEDS):
    """One diagnosis report per noise seed of the record with ``hidden`` effects."""
    kind, duration, rate = excitation
    records = generate_seeds(RIG, kind, hidden, seeds, duration=duration, rate=rate)
    return [diagnose_time_series(d, RIG, effects=candidates) for d in records]


def check_named(rep, name, strength):
    """The report names ``name`` alone, at the noise floor, with its strength recovered."""
    assert rep["effect"] == name
    assert rep["effects"] == [name]
    assert rep["gap_after"] < 1.3  # 1 = noise floor
    for k, v in strength.items():
        est = rep["parameters"][f"{name}.{k}"]
        assert abs(est["value"] - v) < 5 * est["standard_error"] + 0.1 * abs(v)


def share_named(reports, name):
    """Share of reports that name ``name`` first and end below 1.3 × the noise floor."""
    return sum(r["effect"] == name and r["gap_after"] < 1.3 for r in reports) / len(reports)
