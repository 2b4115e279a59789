"""The V&V report as a list of blocks, rendered to markdown and to one self-contained HTML page.

Both renderings come from the same blocks, so ``report.md`` and ``index.html`` hold the same
headings, text, tables and figures. The HTML adds what markdown cannot: colour by the status of
a cell (met, missed, no reference, failed run), from an inline style sheet; it needs no
JavaScript, and its figures are PNG files linked by relative paths.

Inline markup in any text: ```code``` and ``**strong**``, as in markdown.
"""

from __future__ import annotations

import html
import re
from dataclasses import dataclass, field

import numpy as np

#: cell statuses: met target, missed target, no reference series (never a pass), failed run,
#: no target (reported)
STATUSES = ("met", "missed", "noref", "failed", "reported")
#: background colours of the summary matrices; tests/test_report_html.py finds them in the screenshot
#: (no colour is a neutral grey: anti-aliased text is full of those)
MATRIX_COLOURS = {"met": "#8fd19e", "missed": "#f08c8c", "noref": "#bcc4d2", "failed": "#f5b041"}


@dataclass(frozen=True)
class Cell:
    """A table cell whose ``status`` (one of STATUSES, or "") colours it in the HTML."""

    text: str
    status: str = ""


@dataclass(frozen=True)
class Heading:
    level: int
    text: str


@dataclass(frozen=True)
class Text:
    text: str


@dataclass(frozen=True)
class Bullets:
    items: list[str]


@dataclass(frozen=True)
class Table:
    """``rows`` of str or Cell; ``element_id`` names the HTML table; a ``matrix`` table colours
    whole cells by status (other tables colour the text)."""

    header: list[str]
    rows: list[list[str | Cell]]
    element_id: str = ""
    matrix: bool = False


#: the folder of the report's figures, in the report's directory
PLOT_DIR = "plots"


@dataclass(frozen=True)
class Figure:
    """A PNG beside the report, ``path`` relative to the report's directory."""

    path: str
    caption: str


@dataclass(frozen=True)
class Document:
    title: str
    blocks: list = field(default_factory=list)


def format_number(value: float, spec: str) -> str:
    """``value`` in the format ``spec``; a dash for NaN or infinity (a value the archive lacks)."""
    return "—" if not np.isfinite(value) else format(value, spec)


def _cell(value: str | Cell) -> Cell:
    return value if isinstance(value, Cell) else Cell(value)


# --- markdown ---------------------------------------------------------------------------------------

def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def markdown(doc: Document) -> str:
    lines = [f"# {doc.title}", ""]
    for block in doc.blocks:
        if isinstance(block, Heading):
            lines += ["#" * block.level + " " + block.text, ""]
        elif isinstance(block, Text):
            lines += [block.text, ""]
        elif isinstance(block, Bullets):
            lines += [f"- {item}" for item in block.items] + [""]
        elif isinstance(block, Table):
            lines += ["| " + " | ".join(_md_cell(h) for h in block.header) + " |", "|" + "---|" * len(block.header)]
            lines += ["| " + " | ".join(_md_cell(_cell(c).text) for c in row) + " |" for row in block.rows] + [""]
        elif isinstance(block, Figure):
            lines += [f"![{block.caption}]({block.path})", "", f"*{block.caption}*", ""]
        else:
            raise TypeError(f"not a report block: {block!r}")
    return "\n".join(lines)


# --- HTML -------------------------------------------------------------------------------------------

_CODE = re.compile(r"`([^`]+)`")
_STRONG = re.compile(r"\*\*([^*]+)\*\*")


def inline_html(text: str) -> str:
    """Escaped text with ```code``` and ``**strong**`` as HTML elements."""
    return _STRONG.sub(r"<strong>\1</strong>", _CODE.sub(r"<code>\1</code>", html.escape(text, quote=False)))


def anchor(text: str) -> str:
    """The id of a section heading: lower-case words joined by hyphens."""
    return re.sub(r"[^a-z0-9]+", "-", _CODE.sub(r"\1", text).lower()).strip("-")


STYLE = """
body { font-family: "DejaVu Sans", Arial, sans-serif; font-size: 14px; color: #1a1a1a; margin: 1.5em 2em;
       max-width: 1500px; line-height: 1.4; }
h1 { font-size: 24px; margin-bottom: 0.2em; }
h2 { font-size: 19px; border-bottom: 2px solid #445; padding-bottom: 2px; margin-top: 1.6em; }
h3 { font-size: 16px; margin-top: 1.3em; }
h4 { font-size: 14px; margin-top: 1em; }
code { font-family: "DejaVu Sans Mono", monospace; font-size: 12.5px; background: #f1f1f4; padding: 0 2px; }
div.wide { overflow-x: auto; }
table { border-collapse: collapse; margin: 0.5em 0 1em 0; font-size: 12.5px; }
th, td { border: 1px solid #b8b8c0; padding: 3px 7px; text-align: left; vertical-align: top; }
th { background: #e4e6ee; }
tr:nth-child(even) td { background: #fafafc; }
td.met { color: #1e6b2f; font-weight: bold; }
td.missed, td.failed { color: #b01c1c; font-weight: bold; }
td.noref { color: #666; }
table.matrix { font-size: 13.5px; }
table.matrix td { min-width: 7em; padding: 6px 9px; }
table.matrix td:first-child { font-weight: bold; background: #e4e6ee; }
table.matrix td.met { background: MET; color: #0b3d17; }
table.matrix td.missed { background: MISSED; color: #5c0000; }
table.matrix td.noref { background: NOREF; color: #333; font-weight: normal; }
table.matrix td.failed { background: FAILED; color: #4a2500; }
table.matrix td.reported { color: #444; font-weight: normal; }
figure { margin: 0.5em 0 1.2em 0; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 12.5px; color: #444; }
nav { font-size: 13px; margin-bottom: 1em; }
nav a { margin-right: 1em; }
""".replace("MET", MATRIX_COLOURS["met"]).replace("MISSED", MATRIX_COLOURS["missed"]) \
   .replace("NOREF", MATRIX_COLOURS["noref"]).replace("FAILED", MATRIX_COLOURS["failed"])


def _html_table(table: Table) -> list[str]:
    attrs = (f' id="{table.element_id}"' if table.element_id else "") + (' class="matrix"' if table.matrix else "")
    # a table wider than the page (a metric per resolution) scrolls in its own box, not the page
    header = "".join(f"<th>{inline_html(h)}</th>" for h in table.header)
    out = [f'<div class="wide"><table{attrs}>', f"<thead><tr>{header}</tr></thead>",
           "<tbody>"]
    for row in table.rows:
        cells = []
        for value in row:
            cell = _cell(value)
            status = f' class="{cell.status}"' if cell.status else ""
            cells.append(f"<td{status}>{inline_html(cell.text)}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    return out + ["</tbody></table></div>"]


def html_page(doc: Document) -> str:
    """The whole page: inline CSS, a contents line of the level-2 headings, the blocks."""
    sections = [b.text for b in doc.blocks if isinstance(b, Heading) and b.level == 2]
    body = [f"<h1>{inline_html(doc.title)}</h1>",
            "<nav>" + "".join(f'<a href="#{anchor(s)}">{inline_html(s)}</a>' for s in sections) + "</nav>"]
    for block in doc.blocks:
        if isinstance(block, Heading):
            # only the sections get ids (the nav's targets): sub-headings repeat across cases
            ident = f' id="{anchor(block.text)}"' if block.level == 2 else ""
            body.append(f"<h{block.level}{ident}>{inline_html(block.text)}</h{block.level}>")
        elif isinstance(block, Text):
            body.append(f"<p>{inline_html(block.text)}</p>")
        elif isinstance(block, Bullets):
            body.append("<ul>" + "".join(f"<li>{inline_html(item)}</li>" for item in block.items) + "</ul>")
        elif isinstance(block, Table):
            body += _html_table(block)
        elif isinstance(block, Figure):
            body.append(f'<figure><img src="{html.escape(block.path)}" alt="{html.escape(block.caption)}">'
                        f"<figcaption>{inline_html(block.caption)}</figcaption></figure>")
        else:
            raise TypeError(f"not a report block: {block!r}")
    return "\n".join(["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
                      f"<title>{html.escape(doc.title)}</title>", f"<style>{STYLE}</style>", "</head>", "<body>",
                      *body, "</body>", "</html>", ""])
