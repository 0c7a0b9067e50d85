"""``hydrajax chart``: ask the a-priori accuracy chart up to which input frequency
the simplified valve model (3.3) stays within an error bound.

The chart is the result folder of ``hydrajax run sweeps/ch3_chart.toml``
(e_∞ over ζ_h × ε/L × f/f_h, constant chamber volumes); the answer is
interpolated in it (bilinear in ζ_h and ε/L, linear in log f/f_h). A query
outside the chart's ζ_h or ε/L range is refused (exit 2) rather than
extrapolated. Exit codes: 0 answered, 2 bad query or no chart.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from ..workflows.valve_accuracy import ChartQueryError, load_chart, query_chart

DEFAULT_CHART = Path("results") / "ch3_chart"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "chart", help="a-priori accuracy of the simplified valve model from the stored chart",
        description=__doc__.split("\n\n", 1)[1] if __doc__ else None)
    p.add_argument("--zeta", type=float, required=True, help="hydraulic damping ratio ζ_h of eq. (3.9)")
    p.add_argument("--lap-ratio", type=float, required=True,
                   help="lap ratio ε/L, lap over spool stroke (> 0 underlapped, < 0 overlapped)")
    p.add_argument("--bound", type=float, default=0.10,
                   help="allowed e_∞ of Q_L, a fraction (default 0.10 = 10 %%)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--omega-h", type=float, default=None, help="ω_h of eq. (3.9) [rad/s]")
    g.add_argument("--f-h", type=float, default=None, help="f_h = ω_h/2π [Hz]")
    p.add_argument("--chart", type=Path, default=DEFAULT_CHART,
                   help=f"chart result folder (default {DEFAULT_CHART}) or its results.zarr")
    p.add_argument("--json", action="store_true", help="print the answer as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    omega_h = args.omega_h if args.omega_h is not None else (
        2 * math.pi * args.f_h if args.f_h is not None else None)
    try:
        chart = load_chart(args.chart)
        answer = query_chart(chart, zeta=args.zeta, lap_ratio=args.lap_ratio, bound=args.bound,
                             omega_h=omega_h)
    except ChartQueryError as err:
        print(f"error: query outside the chart or invalid: {err}", file=sys.stderr)
        return 2
    except (FileNotFoundError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps({k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                          for k, v in answer.items()}))
    else:
        print(f"zeta_h = {args.zeta:g}, eps/L = {args.lap_ratio:+g}: {answer['message']}")
    return 0
