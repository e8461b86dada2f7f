"""One self-contained HTML page: the headline table, the input file as read, the plots.

:func:`page_html` inlines plotly.js once (``plotly.offline.get_plotlyjs``, the
equivalent of ``include_plotlyjs=True`` for several figures) and every figure's data,
so the page opens from disk with no network and no server. The layout is one column
that follows the window's width (a narrow window included); every plot is responsive.
"""

from __future__ import annotations

import html
import json
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import plotly.graph_objects as go

STYLE = """
body { font-family: system-ui, -apple-system, 'Segoe UI', Roboto, sans-serif; margin: 0;
       color: #222; background: #fff; }
main { max-width: 1200px; margin: 0 auto; padding: 12px; }
h1 { font-size: 1.4em; } h2 { font-size: 1.1em; margin-top: 1.6em; }
pre { background: #f6f6f6; padding: 10px; overflow-x: auto; font-size: 12px;
      line-height: 1.35; white-space: pre; }
.plot { width: 100%; margin: 8px 0 24px 0; }
details summary { cursor: pointer; font-weight: 600; }
"""


def page_html(
    title: str,
    table: str,
    file_as_read: dict[str, Any],
    source: str,
    plots: Sequence[tuple[str, go.Figure]],
    extra_script: str = "",
) -> str:
    """The page: ``title``, the terminal's headline ``table``, the input file as read
    (``file_as_read``, shown as JSON, named ``source``), then each ``(name, figure)`` in
    a ``div`` with id ``plot-<name>`` and class ``plot``; ``extra_script`` runs last."""
    from plotly.offline import get_plotlyjs

    config = {"responsive": True, "displaylogo": False}
    shown = html.escape(json.dumps(file_as_read, indent=2), quote=False)
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{html.escape(title)}</title><style>{STYLE}</style>",
        f"<script>{get_plotlyjs()}</script>",
        "</head><body><main>",
        f"<h1>{html.escape(title)}</h1>",
        f'<pre id="headline">{html.escape(table)}</pre>',
        f"<details><summary>the file as read: {html.escape(source)}</summary>",
        f'<pre id="file-as-read">{shown}</pre>',
        "</details>",
    ]
    for name, fig in plots:
        div = fig.to_html(
            full_html=False,
            include_plotlyjs=False,
            div_id=f"plot-{name}",
            config=config,
            auto_play=False,
        )
        parts.append(f'<div class="plot">{div}</div>')
    if extra_script:
        parts.append(f"<script>{extra_script}</script>")
    parts.append("</main></body></html>")
    return "\n".join(parts) + "\n"
