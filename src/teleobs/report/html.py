"""``report.html``: one self-contained page (figures embedded as data URIs, no network)."""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass, field
from pathlib import Path

STYLE = """
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 1.5em auto; padding: 0 1em;
       color: #222; line-height: 1.4; }
nav.toc { background: #f7f7f7; border: 1px solid #ddd; padding: 0.4em 1em; margin: 1em 0; }
nav.toc ul { margin: 0.2em 0; padding-left: 1.2em; } nav.toc li { margin: 0.1em 0; }
.scroll { overflow-x: auto; max-width: 100%; margin: 0.8em 0 1.6em; }
table { border-collapse: collapse; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.5em; vertical-align: top; }
th { background: #f2f2f2; }
td.pass { background: #e3f6e3; } td.fail { background: #fbe1e1; }
figure { margin: 1.2em 0; } figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.85em; color: #555; }
details { margin: 1em 0; } summary { cursor: pointer; font-weight: 600; }
code { background: #f5f5f5; padding: 0 0.2em; overflow-wrap: anywhere; }
"""

# after load, record how many images decoded and how wide the page is, for a headless
# browser to read from the DOM
CHECK = """
<script>
window.addEventListener("load", function () {
  var imgs = Array.from(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  document.body.setAttribute("data-images-loaded", ok + "/" + imgs.length);
  // wider than the window means sideways scrolling of the whole page
  document.body.setAttribute("data-width", document.documentElement.scrollWidth + "/" +
                             window.innerWidth);
});
</script>
"""


def _cell(text: str) -> str:
    parts = re.split(r"(<br>)", text.strip())
    out = "".join(p if p == "<br>" else html.escape(p) for p in parts)
    return re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", out)


def markdown_table(md: str, table_id: str) -> str:
    """A pipe table (as written by `report.tables`/`report.claims`) as HTML, in a box that
    scrolls sideways on a narrow screen."""
    lines = [ln for ln in md.strip().splitlines() if ln.startswith("|")]
    header = [c for c in lines[0].strip("|").split("|")]
    rows = [ln.strip().strip("|").split("|") for ln in lines[2:]]
    out = [f'<div class="scroll"><table id="{table_id}"><thead><tr>']
    out += [f"<th>{_cell(h)}</th>" for h in header]
    out.append("</tr></thead><tbody>")
    for row in rows:
        out.append("<tr>")
        for cell in row:
            cls = ' class="pass"' if "**pass**" in cell else (
                ' class="fail"' if "**FAIL**" in cell else "")
            out.append(f"<td{cls}>{_cell(cell)}</td>")
        out.append("</tr>")
    out.append("</tbody></table></div>")
    return "".join(out)


def figure(png: Path, root: Path, alt: str) -> str:
    """A figure embedded as a data URI. Its title is in the image, so the caption only links
    the PNG and PDF files (relative to ``root``, the report's directory)."""
    data = base64.b64encode(png.read_bytes()).decode("ascii")
    rel = png.relative_to(root).with_suffix("")
    links = " · ".join(f'<a href="{html.escape(str(rel))}.{ext}">{html.escape(rel.name)}.{ext}'
                       f"</a>" for ext in ("png", "pdf") if png.with_suffix(f".{ext}").exists())
    fid = "-".join(rel.parts)
    return (f'<figure id="{html.escape(fid)}"><img alt="{html.escape(alt)}" '
            f'src="data:image/png;base64,{data}"><figcaption>{links}</figcaption></figure>')


@dataclass
class Section:
    """A titled part of the page (an ``h2``, or an ``h3`` as a child), with its own id."""

    id: str
    title: str
    content: str = ""
    children: list[Section] = field(default_factory=list)


def _toc(sections: list[Section]) -> str:
    def items(secs: list[Section]) -> str:
        return "".join(f'<li><a href="#{s.id}">{html.escape(s.title)}</a>'
                       f"{'<ul>' + items(s.children) + '</ul>' if s.children else ''}</li>"
                       for s in secs)

    return f'<nav class="toc"><b>Contents</b><ul>{items(sections)}</ul></nav>'


def _render(section: Section, level: int) -> str:
    head = f'<h{level} id="{section.id}">{html.escape(section.title)}</h{level}>'
    return head + section.content + "".join(_render(c, level + 1) for c in section.children)


def page(title: str, intro_html: str, sections: list[Section]) -> str:
    """The whole page: title, intro, a table of contents, then the sections."""
    body = [f"<h1>{html.escape(title)}</h1>", intro_html, _toc(sections)]
    body += [_render(s, 2) for s in sections]
    return (f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{html.escape(title)}</title><style>{STYLE}</style></head>"
            f"<body>{''.join(body)}{CHECK}</body></html>\n")


__all__ = ["Section", "figure", "markdown_table", "page"]
