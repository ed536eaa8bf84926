"""The page kit of every ``report.html``: one self-contained, deterministic, offline page.

The run page (:mod:`cosim.report.run_page`), the page of a folder of runs
(:mod:`cosim.report.collection_page`) and the sweep's page (:mod:`cosim.sweep.page`)
are made of these pieces.

Choices
-------
* Figures are SVG inlined as ``data:image/svg+xml;base64`` images: each figure keeps
  its own ids, and the browser reports whether it decoded it (``naturalWidth``).
* Deterministic: same folder content -> same bytes. No date, wall time or absolute
  result path is shown; SVGs are written with a fixed ``svg.hashsalt`` and no date.
* Offline: no external URL; the only script is inline and records, in the
  ``data-check`` attribute of ``<body>``, the JavaScript errors and the rendered size
  of every figure (read by the tests through headless Chromium's ``--dump-dom``), and
  of every table whether part of it is hidden: its right edge beyond the viewport or
  beyond the visible width of a box that clips or scrolls it.
* Wide tables (``<div class="wide">``) span the window's whole width, not the text
  column's, in a smaller font, and scroll sideways only in a window too narrow for them.
"""

from __future__ import annotations

import base64
import html
import json
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from cosim.report.plot import DEFAULT_DPI, figure_bytes

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from cosim.report.render import RenderedFigure

__all__ = [
    "REPORT_FIGURE_RENDER",
    "REPORT_NAME",
    "escape",
    "format_value",
    "html_page",
    "json_details",
    "kv_table",
    "status_badge",
    "svg_img",
]

REPORT_NAME = "report.html"


#: The rendering of a figure inlined in report.html: (format, dpi).
REPORT_FIGURE_RENDER: tuple[str, float] = ("svg", DEFAULT_DPI)


_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:2em auto;max-width:70em;
padding:0 1em;color:#222;background:#fff;line-height:1.4}
h1{font-size:1.6em}h2{font-size:1.25em;border-bottom:1px solid #ddd;padding-bottom:.2em;margin-top:1.6em}
table{border-collapse:collapse;margin:.6em 0}td,th{border:1px solid #ccc;padding:.25em .6em;text-align:left;
vertical-align:top}th{background:#f4f4f4}td.num{text-align:right;font-variant-numeric:tabular-nums}
.status{display:inline-block;padding:.15em .6em;border-radius:.3em;font-weight:bold}
.completed{background:#d9f2dc;color:#14501c}.failed{background:#f9d6d5;color:#7a1410}
figure{margin:1em 0}figure img{max-width:100%;height:auto;display:block}figcaption{color:#555;font-size:.9em}
.note{color:#555}pre{background:#f7f7f7;padding:.6em;overflow:auto;font-size:.85em}
.wide{overflow-x:auto;width:calc(100vw - 2em);margin-left:calc(50% - 50vw + 1em);font-size:.85em}
.wide table{margin:.6em auto}.wide td,.wide th{padding:.2em .4em}
"""


# Runs in the browser: records errors and each figure's rendered size in <body data-check>.
_SCRIPT = """
(function(){var errors=[];
window.addEventListener('error',function(e){errors.push(String(e.message||e.type));});
window.addEventListener('load',function(){var figs=[];
document.querySelectorAll('img.figure').forEach(function(img){var r=img.getBoundingClientRect();
figs.push({id:img.id,complete:img.complete,naturalWidth:img.naturalWidth,width:r.width,height:r.height});});
var tables=[],vw=document.documentElement.clientWidth;
document.querySelectorAll('table').forEach(function(t,i){var r=t.getBoundingClientRect(),edge=vw;
for(var a=t.parentElement;a&&a!==document.documentElement;a=a.parentElement){
if(getComputedStyle(a).overflowX!=='visible'){edge=Math.min(edge,a.getBoundingClientRect().left+a.clientWidth);}}
tables.push({index:i,right:r.right,visibleRight:edge,hidden:r.right>edge+1});});
document.body.setAttribute('data-check',JSON.stringify({errors:errors,figures:figs,tables:tables}));});})();
"""


def escape(value: Any) -> str:
    """``value`` as text safe inside HTML and its attributes."""
    return html.escape(str(value), quote=True)


def format_value(value: Any) -> str:
    """A table cell's text: six significant digits for a float, empty for None."""
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.6g}" if math.isfinite(value) else str(value)
    return str(value)


def svg_img(fig: Figure | RenderedFigure, *, ident: str, alt: str) -> str:
    """``fig``: a matplotlib Figure, or a :class:`cosim.report.render.RenderedFigure` with
    the rendering :data:`REPORT_FIGURE_RENDER`."""
    from cosim.report.render import RenderedFigure

    fmt, dpi = REPORT_FIGURE_RENDER
    svg = fig.data(fmt, dpi) if isinstance(fig, RenderedFigure) else figure_bytes(fig, fmt, dpi=dpi)
    data = base64.b64encode(svg).decode("ascii")
    return f'<img class="figure" id="{escape(ident)}" alt="{escape(alt)}" src="data:image/svg+xml;base64,{data}">'


def html_page(title: str, body: str) -> str:
    """The whole page around ``body``: the style sheet and the check script inlined."""
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f'<meta name="viewport" content="width=device-width, initial-scale=1">\n<title>{escape(title)}</title>\n'
        f"<style>{_CSS}</style>\n<script>{_SCRIPT}</script>\n</head>\n<body>\n{body}\n</body>\n</html>\n"
    )


def status_badge(status: str, text: str | None = None) -> str:
    """A status as a coloured badge: completed green, anything else (failed, crashed, hung,
    timed out, a sweep's missing sample) styled as a failure."""
    look = "completed" if status == "completed" else "failed"
    return f'<span class="status {look}">{escape(status if text is None else text)}</span>'


def kv_table(pairs: Sequence[tuple[str, Any]]) -> str:
    """A two-column table of ``(name, value)`` pairs; pairs with a None value are left out."""
    rows = [f"<tr><th>{escape(k)}</th><td>{escape(format_value(v))}</td></tr>" for k, v in pairs if v is not None]
    return "<table>" + "".join(rows) + "</table>" if rows else '<p class="note">none recorded</p>'


def json_details(summary_text: str, value: Any) -> str:
    """``value`` as indented JSON in a folded ``<details>`` block titled ``summary_text``."""
    text = json.dumps(value, indent=2, sort_keys=True, default=str, allow_nan=True)
    return f"<details><summary>{escape(summary_text)}</summary><pre>{escape(text)}</pre></details>"
