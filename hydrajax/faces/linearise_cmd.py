"""``hydrajax linearise CIRCUIT --input PATH --output NAME``: poles and frequency response of a circuit.

Reads a circuit file (a ``[circuit]`` table; see docs/circuits.md), takes its
initial state as the operating point (``--equilibrium STATES`` first solves
for the states named, holding the others), linearises it from the input at
``--input`` (a parameter path, or a valve's command signal, whose value is
then the input) to the state or output ``--output``, and prints every mode
(natural frequency, damping ratio) and the response at ``--frequencies``.
With ``--out DIR`` it also writes ``DIR/bode.csv`` and ``DIR/bode.png``. Exit
codes: 0 done, 2 invalid circuit, path or operating point.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from .._checks import ParameterError
from ..io.schema import ConfigError
from ..units import QuantityError, to_si
from ..workflows.linearisation import OperatingPointError, equilibrium, linearise
from .config.circuit import read_circuit_file
from .figures._plot import pyplot, save


def register(subparsers) -> None:
    p = subparsers.add_parser("linearise", help="poles and frequency response of a circuit",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("circuit", type=Path, help="circuit file (a [circuit] table)")
    p.add_argument("--input", required=True,
                   help="parameter path or valve command (e.g. elements.valve.command)")
    p.add_argument("--output", required=True, help="state or output name (e.g. cylinder.v_p)")
    p.add_argument("--frequencies", default="1 Hz,10 Hz,100 Hz",
                   help="comma-separated frequencies with units (default: 1 Hz,10 Hz,100 Hz)")
    p.add_argument("--equilibrium", default=None,
                   help="comma-separated states to solve for f(y) = 0 (default: the initial state)")
    p.add_argument("--out", type=Path, default=None, help="folder for bode.csv and bode.png")
    p.set_defaults(func=run)


def run(args) -> int:
    try:
        netlist, _ = read_circuit_file(args.circuit)
        circuit = netlist.build()
        freqs = [to_si(f.strip(), "Hz") for f in args.frequencies.split(",")]
        state = None
        if args.equilibrium:
            state = equilibrium(circuit, free=[s.strip() for s in args.equilibrium.split(",")])
        lin = linearise(circuit, args.input, args.output, state=state)
    except (ConfigError, ParameterError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except QuantityError as err:
        print(f"error: --frequencies: {err}", file=sys.stderr)
        return 2
    except (KeyError, ValueError, OperatingPointError) as err:
        print(f"error: {err.args[0] if err.args else err}", file=sys.stderr)
        return 2
    print(f"{args.circuit}: {len(lin.state_names)} states, linearised from {args.input} to "
          f"{args.output}")
    print("modes (natural frequency, damping ratio):")
    for m in lin.modes():
        w = m["natural_frequency"]
        kind = "oscillatory" if m["pole"].imag > 0 else "real"
        print(f"  {kind:11s} ω_n {w:10.4g} rad/s  f_n {w / (2 * math.pi):10.4g} Hz  "
              f"ζ {m['damping_ratio']:.4g}")
    h = lin.frequency_response(freqs)
    phase = np.degrees(np.unwrap(np.angle(h)))
    print("frequency [Hz]  |H|         phase [deg]")
    for f, hk, ph in zip(freqs, h, phase):
        print(f"  {f:12.4g}  {abs(hk):10.4g}  {ph:9.2f}")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        np.savetxt(args.out / "bode.csv", np.column_stack([freqs, np.abs(h), phase]),
                   delimiter=",", header="frequency_Hz,magnitude,phase_deg", comments="")
        plt = pyplot()
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.4, 5.6), sharex=True)
        a1.loglog(freqs, np.abs(h), "-o")
        a1.set_ylabel(f"|{args.output} / {args.input.split('.')[-1]}|")
        a2.semilogx(freqs, phase, "-o")
        a2.set_ylabel("phase [deg]")
        a2.set_xlabel("frequency [Hz]")
        for a in (a1, a2):
            a.grid(True, which="both", alpha=0.3)
        a1.set_title(f"{args.circuit.name}: {args.output} per {args.input}", fontsize=9)
        save(fig, plt, args.out, "bode")
        print(f"figure:  {args.out / 'bode.png'} (+ .pdf)")
        print(f"table:   {args.out / 'bode.csv'}")
    return 0
