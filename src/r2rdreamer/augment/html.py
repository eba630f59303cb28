"""``RUN/report.html``: one self-contained page (no network) to look at a run before training on
it. The run summary (requested / produced, candidates, rejections by reason with advice,
seconds per stage, per node), the placement maps (embedded), and per produced episode its
placement, its side-by-side preview when one was written (H.264, plays inline) and its replay
verdict when a ``sim replay`` report is given. Written by every ``augment`` run and by
``r2rdreamer report RUN``.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import Any

from r2rdreamer.augment.report import load_run_report
from r2rdreamer.core.errors import InputError
from r2rdreamer.io.base import atomic_output

PAGE = "report.html"
STYLE = """
body { font-family: system-ui, sans-serif; margin: 24px; color: #222; max-width: 1200px; }
table { border-collapse: collapse; margin: 8px 0 16px; }
td, th { border: 1px solid #ccc; padding: 3px 8px; text-align: left; font-size: 14px; }
th { background: #f3f3f3; }
.episode { border-top: 1px solid #ddd; padding: 12px 0; }
.ok { color: #1a7f37; font-weight: 600; } .fail { color: #c62828; font-weight: 600; }
video { max-width: 100%; background: #000; }
img { max-width: 100%; }
"""
CHECK_VIDEOS = """
window.addEventListener("load", () => {
  const videos = Array.from(document.querySelectorAll("video"));
  const report = () => {
    const ready = videos.filter(v => v.readyState >= 2).length;
    document.body.dataset.videosReady = ready + "/" + videos.length;
  };
  videos.forEach(v => v.addEventListener("loadeddata", report));
  report();
});
"""


def _table(rows: list[tuple[Any, ...]], header: tuple[str, ...]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _summary(report: dict[str, Any]) -> str:
    rows = [("requested", report.get("requested")), ("produced", report.get("produced")),
            ("candidates drawn", report.get("attempts")), ("completion", report.get("completion")),
            ("format", report.get("format")), ("workers", report.get("workers"))]
    out = [_table(rows, ("", "value"))]
    if report.get("warnings"):
        out.append("<h3>Warnings</h3><ul>" + "".join(f"<li>{html.escape(w)}</li>" for w in report["warnings"])
                   + "</ul>")
    if report.get("rejections"):
        out.append("<h3>Rejected candidates</h3>" + _table(sorted(report["rejections"].items()), ("reason", "count")))
    if report.get("advice"):
        out.append("<ul>" + "".join(f"<li>{html.escape(a)}</li>" for a in report["advice"]) + "</ul>")
    seconds = report.get("seconds", {})
    if seconds:
        out.append("<h3>Seconds per stage</h3>" + _table([(k, f"{v:.1f}") for k, v in seconds.items()],
                                                         ("stage", "seconds (summed over workers)")))
    nodes = report.get("per_node", {})
    if len(nodes) > 1:
        out.append("<h3>Per node</h3>" + _table(
            [(n, v["jobs"], len(v["episodes"]), f"{sum(v['seconds'].values()):.1f}") for n, v in nodes.items()],
            ("node", "jobs", "episodes", "seconds")))
    return "\n".join(out)


def _image(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    return f'<img alt="{html.escape(path.name)}" src="data:image/png;base64,{data}">'


def _replay_verdicts(replay: Path | None) -> dict[str, dict[str, Any]]:
    if replay is None:
        return {}
    try:
        data = json.loads(Path(replay).read_text())
        return {r["episode_id"]: r for r in data["per_episode"]}
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise InputError(f"not a `sim replay` report ({type(err).__name__}: {err})", str(replay)) from None


def _episode(run: Path, episode_id: str, placed: dict[str, dict], verdict: dict[str, Any] | None) -> str:
    out = [f'<div class="episode"><h3>{html.escape(episode_id)}</h3>']
    if verdict is not None:
        cls, text = ("ok", "replay: solved") if verdict.get("success") else ("fail", f"replay: {verdict.get('reason')}")
        out.append(f'<p class="{cls}">{html.escape(text)}</p>')
    if placed:
        out.append(_table([(n, f"{p['x']:.3f}", f"{p['y']:.3f}", f"{p['yaw_deg']:.1f}") for n, p in placed.items()],
                          ("object", "x (m)", "y (m)", "turn (deg)")))
    preview = run / "previews" / f"{episode_id}.mp4"
    if preview.is_file():
        out.append(f'<video controls muted loop preload="auto" src="previews/{html.escape(preview.name)}"></video>'
                   "<p>source | control | holes | completed</p>")
    out.append("</div>")
    return "\n".join(out)


def write_html_report(run: Path, replay: Path | None = None) -> Path:
    """Write ``RUN/report.html`` from ``RUN/augment_report.json`` and ``RUN/previews`` (whole or
    not at all); ``replay``: a ``sim replay`` report of ``RUN/dataset`` for the verdicts."""
    run = Path(run)
    report = load_run_report(run)
    verdicts = _replay_verdicts(replay)
    maps = sorted((run / "previews").glob("placements_*.png")) if (run / "previews").is_dir() else []
    body = [f"<h1>Augment run {html.escape(run.name)}</h1>", _summary(report)]
    if verdicts:
        wins = sum(bool(v.get("success")) for v in verdicts.values())
        body.append(f"<p>Replay in the simulator: {wins} of {len(verdicts)} episodes solved.</p>")
    if maps:
        body.append("<h2>Placements</h2>" + "".join(_image(m) for m in maps))
    placements = report.get("placements", {})
    episodes = report.get("episodes", [])
    if episodes:
        body.append(f"<h2>Episodes ({len(episodes)})</h2>")
        body += [_episode(run, e, placements.get(e, {}), verdicts.get(e)) for e in episodes]
    page = (f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{html.escape(run.name)}</title>"
            f"<style>{STYLE}</style><script>{CHECK_VIDEOS}</script></head><body>" + "\n".join(body) + "</body></html>")
    out = run / PAGE
    with atomic_output(out, overwrite=True) as tmp:
        tmp.write_text(page, encoding="utf-8")
    return out
