"""The HTML of a report: one file, no external scripts, styles, fonts or images."""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Iterable, Sequence
from typing import Any

import plotly.graph_objects as go
import plotly.io as pio
from plotly.offline import get_plotlyjs

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 0;
       color: #1d2330; background: #f6f7f9; }
header { background: #1d2a44; color: #fff; padding: 1.2em 2em; }
header h1 { margin: 0 0 .3em 0; font-size: 1.5em; }
header code { background: rgba(255,255,255,.12); color: #fff; }
nav a { color: #cfe0ff; margin-right: 1.2em; }
main { max-width: 1100px; margin: 0 auto; padding: 1em 2em 3em; }
section { background: #fff; border-radius: 6px; padding: .8em 1.4em 1.2em; margin: 1.2em 0;
          box-shadow: 0 1px 3px rgba(0,0,0,.08); }
h2 { font-size: 1.2em; border-bottom: 1px solid #e3e6eb; padding-bottom: .3em; }
table { border-collapse: collapse; font-size: .9em; margin: .4em 0; }
th, td { border: 1px solid #dde1e7; padding: .25em .6em; text-align: left; }
th { background: #eef1f5; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
code, pre { font-family: ui-monospace, "SFMono-Regular", Menlo, Consolas, monospace;
            background: #f0f2f5; border-radius: 3px; padding: .1em .3em; }
pre { padding: .8em; overflow-x: auto; }
img { max-width: 100%; border: 1px solid #e3e6eb; }
.status-ok { color: #1a7f37; font-weight: 600; }
.status-bad { color: #c62828; font-weight: 600; }
.plot { min-height: 420px; }
.scroll { overflow-x: auto; max-width: 100%; }
"""


def esc(value: object) -> str:
    """HTML-escaped text of ``value``."""
    return html.escape(str(value))


def cell(value: object) -> str:
    """A table cell: numbers right-aligned with 4 significant digits, a dash for none."""
    if value is None:
        return "<td>-</td>"
    if isinstance(value, float):
        return f'<td class="num">{value:.4g}</td>'
    if isinstance(value, int) and not isinstance(value, bool):
        return f'<td class="num">{value}</td>'
    return f"<td>{esc(value)}</td>"


def table(header: Sequence[str], rows: Iterable[Sequence[object]]) -> str:
    """An HTML table."""
    head = "".join(f"<th>{esc(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(cell(v) for v in row) + "</tr>" for row in rows)
    return (f'<div class="scroll"><table><thead><tr>{head}</tr></thead><tbody>{body}</tbody>'
            "</table></div>")


def plot(fig: go.Figure, div_id: str) -> str:
    """A plotly figure as a ``div``; the library itself is inlined once by :func:`page`."""
    return pio.to_html(fig, include_plotlyjs=False, full_html=False, div_id=div_id,
                       config={"displaylogo": False, "responsive": True,
                               "toImageButtonOptions": {"format": "png"}})


def image(data: bytes, mime: str, alt: str) -> str:
    """An image embedded as a data URI."""
    b64 = base64.b64encode(data).decode("ascii")
    return f'<img src="data:{mime};base64,{b64}" alt="{esc(alt)}">'


def details(summary: str, obj: Any) -> str:
    """A collapsed block with ``obj`` as indented JSON."""
    text = esc(json.dumps(obj, indent=2, default=str))
    return f"<details><summary>{esc(summary)}</summary><pre>{text}</pre></details>"


def section(anchor: str, title: str, body: str) -> str:
    """A titled section of the page."""
    return f'<section id="{anchor}"><h2>{esc(title)}</h2>{body}</section>'


def page(title: str, subtitle: str, sections: Sequence[tuple[str, str, str]]) -> str:
    """The whole document: ``sections`` are ``(anchor, title, body html)``."""
    nav = "".join(f'<a href="#{a}">{esc(t)}</a>' for a, t, _ in sections)
    body = "".join(section(a, t, b) for a, t, b in sections)
    return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{esc(title)}</title><style>{_CSS}</style>"
            f"<script type=\"text/javascript\">{get_plotlyjs()}</script></head>"
            f"<body><header><h1>{esc(title)}</h1><div>{subtitle}</div><nav>{nav}</nav></header>"
            f"<main>{body}</main></body></html>\n")
