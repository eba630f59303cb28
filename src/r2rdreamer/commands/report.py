"""``r2rdreamer report RUN``: rebuild an augment run's ``report.html`` (``augment.html``), with the
verdicts of a ``sim replay`` report when one is given; ``r2rdreamer view RUN --episode K``: a
rerun recording of one episode (``augment.view``)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="rebuild RUN/report.html, the page to look at an augment run")
    p.add_argument("run", type=Path, help="an augment run directory")
    p.add_argument("--replay", type=Path, default=None, help="a `sim replay` report of RUN/dataset: its verdicts")
    p.set_defaults(handler=run_report_command)

    p = sub.add_parser("view", help="write a rerun recording (.rrd) of one augmented episode, in 3D over time")
    p.add_argument("run", type=Path, help="an augment run directory")
    p.add_argument("--episode", required=True, help="its index in the run (0, 1, ...) or its id")
    p.add_argument("--out", type=Path, default=None, help="the .rrd file (default RUN/views/<episode>.rrd)")
    p.set_defaults(handler=run_view)


def run_report_command(args: argparse.Namespace) -> int:
    from r2rdreamer.augment.html import write_html_report

    path = write_html_report(args.run, args.replay)
    print(f"wrote {path}")
    return 0


def run_view(args: argparse.Namespace) -> int:
    from r2rdreamer.augment.view import view_episode

    path = view_episode(args.run, args.episode, args.out)
    print(f"wrote {path}: open it with `rerun {path}`")
    return 0
