"""``r2rdreamer report RUN``: rebuild an augment run's ``report.html`` (``augment.html``), with the
verdicts of a ``sim replay`` report when one is given."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="rebuild RUN/report.html, the page to look at an augment run")
    p.add_argument("run", type=Path, help="an augment run directory")
    p.add_argument("--replay", type=Path, default=None, help="a `sim replay` report of RUN/dataset: its verdicts")
    p.set_defaults(handler=run_report_command)


def run_report_command(args: argparse.Namespace) -> int:
    from r2rdreamer.augment.html import write_html_report

    path = write_html_report(args.run, args.replay)
    print(f"wrote {path}")
    return 0
