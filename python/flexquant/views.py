"""Notebook views: the HTML tables behind ``_repr_html_`` of results,
scenarios, stability reports and sweep summaries."""

from __future__ import annotations

import html
from collections.abc import Sequence


def html_table(
    title: str, rows: Sequence[Sequence[str]], header: Sequence[str] | None = None
) -> str:
    """An HTML table with a caption; every cell escaped."""

    def cells(tag: str, row: Sequence[str]) -> str:
        return "".join(f"<{tag} style='text-align:left'>{html.escape(c)}</{tag}>" for c in row)

    head = f"<thead><tr>{cells('th', header)}</tr></thead>" if header else ""
    body = "".join(f"<tr>{cells('td', r)}</tr>" for r in rows)
    return (
        f"<table><caption><b>{html.escape(title)}</b></caption>{head}<tbody>{body}</tbody></table>"
    )
