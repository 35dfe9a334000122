"""Hooks of the documentation site (``mkdocs.yml``, ``hooks:``).

The agent tables of ``docs/config.md`` are written from the classes' declarations each time
the site is built (:func:`pinfollow.config.docs_tables.render`), so a new follower or leader type
appears on the site with no edit of the page. The committed page holds the tables as they
were last refreshed (``python -m pinfollow.config.docs_tables --write``), for readers of the
repository.
"""

from __future__ import annotations

from typing import Any

from pinfollow.config.docs_tables import render

#: The page whose generated blocks are filled in.
CONFIG_PAGE = "config.md"


def on_page_markdown(markdown: str, page: Any, **_: Any) -> str:
    """``config.md`` with its agent tables generated afresh; every other page as it is."""
    if page.file.src_uri == CONFIG_PAGE:
        return render(markdown)
    return markdown
