"""The pieces every report page is made of: the stylesheet, number formatting, tables, SVG figures, the source
line under each table, the provenance section and the page around them. One self-contained HTML file, no
network at view time."""

from __future__ import annotations

import html
import io
import json
import re
import time
from pathlib import Path
from typing import Any

import numpy as np

CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2em auto;max-width:70em;color:#222;
padding:0 1em}
h1{font-size:1.6em}h2{font-size:1.25em;border-bottom:1px solid #ccc;margin-top:2em}
table{border-collapse:collapse;margin:.5em 0 1em}td,th{border:1px solid #ddd;padding:.25em .6em;text-align:right}
th{background:#f4f4f4}td.l,th.l{text-align:left}.key{font-family:monospace;font-size:.85em;color:#555}
.prov{font-size:.85em}pre{background:#f7f7f7;padding:.6em;overflow:auto;font-size:.8em}figure{margin:1em 0}
figcaption{font-size:.85em;color:#555}.note{color:#555;font-size:.9em}
"""


def fmt(v: Any) -> str:
    if isinstance(v, (float, np.floating)):
        if not np.isfinite(v):
            return str(v)
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(fmt(x) for x in v) + "]"
    if isinstance(v, dict):
        return ", ".join(f"{k}: {fmt(x)}" for k, x in v.items())
    return html.escape(str(v))


def table(rows: list[dict], caption: str = "", cls: str = "") -> str:
    if not rows:
        return "<p class='note'>(empty)</p>"
    cols = list(rows[0])
    head = "".join(
        f"<th class='l'>{html.escape(str(c))}</th>" if i == 0 else f"<th>{html.escape(str(c))}</th>"
        for i, c in enumerate(cols)
    )
    body = "".join(
        "<tr>"
        + "".join(
            (f"<td class='l'>{fmt(r[c])}</td>" if i == 0 else f"<td>{fmt(r[c])}</td>") for i, c in enumerate(cols)
        )
        + "</tr>"
        for r in rows
    )
    cap = f"<caption class='key'>{caption}</caption>" if caption else ""
    return f"<table class='{cls}'>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def source(art) -> str:
    state = "read from the store" if art.cached else f"computed in {art.summary.get('wall_time_s', float('nan')):.1f} s"
    return f"{art.stage} artifact <a href='#prov-{art.stage}'>{art.key}</a> ({state})"


def matrix_rows(art, name: str) -> list[dict]:
    t = art.table[art.table["matrix"] == name]
    rows: dict[str, dict] = {}
    for r, c, v in zip(t["row"], t["col"], t["value"]):
        rows.setdefault(r, {"": r})[c] = v
    return list(rows.values())


def svg(fig) -> str:
    buf = io.StringIO()
    fig.savefig(buf, format="svg", bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    svg = buf.getvalue()
    svg = svg[svg.index("<svg") :]
    return re.sub(r"<metadata>.*?</metadata>", "", svg, flags=re.S)  # RDF block: no value to a reader


def figure(fig, caption: str) -> str:
    return f"<figure>{svg(fig)}<figcaption>{caption}</figcaption></figure>"


def provenance(arts) -> str:
    parts = ["<h2 id='provenance'>Provenance</h2>"]
    for name, art in arts.items():
        parts.append(
            f"<h3 id='prov-{name}'>{name}: <span class='key'>{art.key}</span></h3><div class='prov'>"
            f"<p>File <code>{html.escape(str(art.path))}</code>; "
            f"{'read from the store (not recomputed by this run)' if art.cached else 'computed by this run'}; "
            f"wall time {art.summary.get('wall_time_s', float('nan')):.2f} s; upstream "
            f"{fmt(art.upstream) or '(none)'}.</p>"
            f"<pre>{html.escape(json.dumps(art.config, indent=1))}</pre>"
            f"<p class='note'>versions: {fmt(art.versions)}</p></div>"
        )
    return "\n".join(parts)


def page(title: str, parts: list[str]) -> str:
    """A whole report page: ``parts`` (HTML) under the stylesheet."""
    return "\n".join(
        [
            f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{CSS}</style></head><body>",
            *parts,
            "</body></html>",
        ]
    )


def run_note(study, overrides: list[str] | None, extra: str = "") -> str:
    """The line under a report's title: the overrides, when it was made and where its artifacts are."""
    return (
        f"<p class='note'>Command-line overrides: <code>{html.escape(' '.join(overrides or []) or '(none)')}</code>. "
        f"Generated {time.strftime('%Y-%m-%d %H:%M:%S')}. Artifact store: "
        f"<code>{html.escape(str(Path(study.store).resolve()))}</code>.{(' ' + extra) if extra else ''}</p>"
    )
