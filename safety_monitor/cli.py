"""The ``safety-monitor`` command line."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict

from robots import ROBOTS, SafetyMonitorError, load_spec


def _stand(args: argparse.Namespace) -> int:
    from safety_monitor.stand import stand

    summary = stand(load_spec(args.robot), duration_s=args.duration)
    if args.json:
        print(json.dumps(asdict(summary)))
        return 0
    rows = [
        ("robot", summary.robot),
        ("mass [kg]", f"{summary.mass_kg:.2f}"),
        ("duration [s]", f"{summary.duration_s:.1f}"),
        ("CoM height over mid-sole [m]", f"{summary.com_height_m:.4f}"),
        ("CoM horizontal drift [m]", f"{summary.com_drift_m:.4f}"),
        ("max |ZMP - CoM projection| [m]", f"{summary.zmp_com_distance_max_m:.4f}"),
        ("min ZMP margin to support edge [m]", f"{summary.zmp_margin_min_m:.4f}"),
        ("min capture-point margin [m]", f"{summary.capture_point_margin_min_m:.4f}"),
        ("support polygon area [m^2]", f"{summary.support_area_m2:.4f}"),
        ("sole normal forces L/R [N]", "{:.1f} / {:.1f}".format(*summary.sole_normal_forces_n)),
        ("stood", str(summary.stood)),
    ]
    width = max(len(k) for k, _ in rows)
    for key, value in rows:
        print(f"{key:<{width}}  {value}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="safety-monitor", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("stand", help="stand a robot in MuJoCo and print CoM, ZMP and margins")
    p.add_argument("--robot", default="talos", help=f"one of {', '.join(sorted(ROBOTS))}")
    p.add_argument("--duration", type=float, default=3.0, help="simulated time [s]")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_stand)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except SafetyMonitorError as exc:
        print(f"safety-monitor: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
