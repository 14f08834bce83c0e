"""A study report's markdown (``hybrid report``'s report.md) as HTML for the view's page.

Only what the reports write: ``#`` headings, pipe tables, paragraphs, ``-`` lists, ``**bold**``,
```code``` and ``![alt](file.png)`` images (pointed at the report's own figure route). Every piece
of text is escaped first, so a report cannot put markup of its own into the page.
"""

from __future__ import annotations

import html
import re
from urllib.parse import quote

_BOLD = re.compile(r"\*\*(.+?)\*\*")
_CODE = re.compile(r"`([^`]+)`")
_IMAGE = re.compile(r"!\[([^\]]*)\]\(([^)\s]+)\)")


def _inline(text: str, image_base: str) -> str:
    def image(match: re.Match) -> str:
        name = match.group(2).rsplit("/", 1)[-1]
        return f'<img alt="{match.group(1)}" src="{image_base}{quote(html.unescape(name))}">'

    out = html.escape(text, quote=True)
    out = _IMAGE.sub(image, out)
    out = _CODE.sub(r"<code>\1</code>", out)
    return _BOLD.sub(r"<strong>\1</strong>", out)


def _cells(line: str) -> list[str]:
    return [cell.strip() for cell in line.strip().strip("|").split("|")]


def to_html(text: str, image_base: str = "") -> str:
    """The markdown of a report as an HTML fragment."""
    lines = text.splitlines()
    out: list[str] = []
    paragraph: list[str] = []
    i = 0

    def flush() -> None:
        if paragraph:
            out.append(f"<p>{_inline(' '.join(paragraph), image_base)}</p>")
            paragraph.clear()

    while i < len(lines):
        line = lines[i]
        stripped = line.strip()
        if not stripped:
            flush()
            i += 1
        elif stripped.startswith("#"):
            flush()
            level = min(6, len(stripped) - len(stripped.lstrip("#")))
            out.append(f"<h{level}>{_inline(stripped[level:].strip(), image_base)}</h{level}>")
            i += 1
        elif stripped.startswith("|") and i + 1 < len(lines) and set(lines[i + 1].strip()) <= set("|-: "):
            flush()
            header = _cells(stripped)
            rows = []
            i += 2
            while i < len(lines) and lines[i].strip().startswith("|"):
                rows.append(_cells(lines[i]))
                i += 1
            head = "".join(f"<th>{_inline(c, image_base)}</th>" for c in header)
            body = "".join(
                "<tr>" + "".join(f"<td>{_inline(c, image_base)}</td>" for c in row) + "</tr>" for row in rows
            )
            out.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
        elif stripped.startswith(("- ", "* ")):
            flush()
            items = []
            while i < len(lines) and lines[i].strip().startswith(("- ", "* ")):
                items.append(f"<li>{_inline(lines[i].strip()[2:], image_base)}</li>")
                i += 1
            out.append(f"<ul>{''.join(items)}</ul>")
        else:
            paragraph.append(stripped)
            i += 1
    flush()
    return "\n".join(out)
