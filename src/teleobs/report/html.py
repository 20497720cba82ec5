"""``report.html``: one self-contained page (figures embedded as data URIs, no network)."""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

STYLE = """
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 1.5em auto; padding: 0 1em;
       color: #222; line-height: 1.4; }
table { border-collapse: collapse; margin: 0.8em 0 1.6em; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.5em; vertical-align: top; }
th { background: #f2f2f2; }
td.pass { background: #e3f6e3; } td.fail { background: #fbe1e1; }
figure { margin: 1.2em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #444; }
code { background: #f5f5f5; padding: 0 0.2em; }
"""

# after load, record how many images decoded, for a headless browser to read from the DOM
CHECK = """
<script>
window.addEventListener("load", function () {
  var imgs = Array.from(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  document.body.setAttribute("data-images-loaded", ok + "/" + imgs.length);
});
</script>
"""


def _cell(text: str) -> str:
    parts = re.split(r"(<br>)", text.strip())
    out = "".join(p if p == "<br>" else html.escape(p) for p in parts)
    return re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", out)


def markdown_table(md: str, table_id: str) -> str:
    """A pipe table (as written by `report.tables`/`report.claims`) as HTML."""
    lines = [ln for ln in md.strip().splitlines() if ln.startswith("|")]
    header = [c for c in lines[0].strip("|").split("|")]
    rows = [ln.strip().strip("|").split("|") for ln in lines[2:]]
    out = [f'<table id="{table_id}"><thead><tr>']
    out += [f"<th>{_cell(h)}</th>" for h in header]
    out.append("</tr></thead><tbody>")
    for row in rows:
        out.append("<tr>")
        for cell in row:
            cls = ' class="pass"' if "**pass**" in cell else (
                ' class="fail"' if "**FAIL**" in cell else "")
            out.append(f"<td{cls}>{_cell(cell)}</td>")
        out.append("</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def page(title: str, intro_html: str, sections: list[tuple[str, str]],
         figures: list[tuple[Path, str]]) -> str:
    """The whole page: intro, titled sections (HTML), then every figure with its caption."""
    body = [f"<h1>{html.escape(title)}</h1>", intro_html]
    for heading, content in sections:
        body.append(f"<h2>{html.escape(heading)}</h2>{content}")
    body.append("<h2>Figures</h2>")
    for path, cap in figures:
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        body.append(f'<figure id="{path.stem}"><img alt="{html.escape(cap)}" '
                    f'src="data:image/png;base64,{data}"><figcaption>{html.escape(cap)}'
                    f"</figcaption></figure>")
    return (f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{html.escape(title)}</title><style>{STYLE}</style></head>"
            f"<body>{''.join(body)}{CHECK}</body></html>\n")


__all__ = ["markdown_table", "page"]
