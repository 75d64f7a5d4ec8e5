"""Griffe extension for the API pages: render auvtrack's plain-text docstrings as written.

auvtrack's docstrings are plain text in the numpy style, with two habits that Markdown
reads differently from a person:

* units in brackets after an index: ``breaks[i] [m]`` is, to Markdown, the reference link
  ``[i][m]`` to an object ``m`` that does not exist, a warning that fails
  ``mkdocs build --strict``.  The second bracket of every ``] [`` is escaped.
* Sphinx roles such as ``:class:`~auvtrack.errors.SingularityError``` would show the role
  literally.  They become inline code of the name (the last component for ``~name``, the
  title for ``title <target>``).

Nothing else in a docstring is changed.
"""

from __future__ import annotations

import re

import griffe

_INDEX_THEN_BRACKET = re.compile(r"\]([ \t]+)\[")
_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|attr|data|exc|obj|const|term|ref):`([^`]+)`")


def _role_text(match: re.Match) -> str:
    target = match.group(1).strip()
    titled = re.fullmatch(r"(.+?)\s*<([^>]+)>", target)
    if titled:
        text = titled.group(1)
    elif target.startswith("~"):
        text = target[1:].rsplit(".", 1)[-1]
    else:
        text = target.lstrip(".")
    return f"`{text}`"


def plain_text(value: str) -> str:
    """The docstring text with the two rewrites of the module notes."""
    value = _INDEX_THEN_BRACKET.sub(r"]\1\\[", value)
    if ":`" in value:
        value = _ROLE.sub(_role_text, value)
    return value


class PlainTextDocstrings(griffe.Extension):
    """Apply :func:`plain_text` to every docstring."""

    def on_object(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = plain_text(obj.docstring.value)
