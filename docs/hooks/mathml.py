r"""MkDocs hook: render the pages' TeX as MathML at build time, so math needs no script.

``pymdownx.arithmatex`` (``generic: true``) turns ``$...$`` into
``<span class="arithmatex">\(...\)</span>`` and ``$$...$$`` into
``<div class="arithmatex">\[...\]</div>``. This hook replaces each with the MathML that
``latex2mathml`` produces. Browsers render MathML natively (Chromium 109+, Firefox,
Safari), so the built site shows its formulas offline, with no CDN and no JavaScript, and
the build itself needs no network.

A formula that does not convert, or that uses a command ``latex2mathml`` does not know
(it would show the raw ``\command``), fails the build with the formula in the message.
"""

from __future__ import annotations

import html
import re
from collections.abc import Iterator

_INLINE = re.compile(r'<span class="arithmatex">\\\((?P<tex>.*?)\\\)</span>', re.S)
_BLOCK = re.compile(r'<div class="arithmatex">\\\[(?P<tex>.*?)\\\]</div>', re.S)
# The Markdown source forms, for checking formulas without building (tests/test_spec.py).
_SOURCE = re.compile(
    r"(?<![\\$])\$\$(?P<block>.+?)\$\$|(?<![\\$\w])\$(?P<inline>[^$\n]+?)\$(?!\w)", re.S
)
_FENCE = re.compile(r"^```.*?^```|`[^`\n]*`", re.S | re.M)


def to_mathml(tex: str, display: bool) -> str:
    """MathML for ``tex``; ``ValueError`` naming the formula if it cannot be converted."""
    from latex2mathml.converter import convert

    try:
        out = convert(tex, display="block" if display else "inline")
    except Exception as exc:  # latex2mathml raises its own exception types
        raise ValueError(f"cannot convert {tex!r}: {type(exc).__name__} {exc}") from exc
    unknown = re.findall(r"<m[io][^>]*>(\\[A-Za-z]+)</m[io]>", out)
    if unknown:
        raise ValueError(f"unknown command(s) {', '.join(unknown)} in {tex!r}")
    return out


def formulas(markdown: str) -> Iterator[tuple[str, bool]]:
    """The TeX formulas of a Markdown page, as (tex, display), outside code."""
    text = _FENCE.sub("", markdown)
    for m in _SOURCE.finditer(text):
        if m.group("block") is not None:
            yield m.group("block").strip(), True
        else:
            yield m.group("inline").strip(), False


def on_page_content(html_text: str, page: object, config: object, files: object) -> str:
    """MkDocs event: replace arithmatex's output with MathML."""

    def inline(m: re.Match) -> str:
        return to_mathml(html.unescape(m.group("tex")), display=False)

    def block(m: re.Match) -> str:
        return to_mathml(html.unescape(m.group("tex")), display=True)

    return _INLINE.sub(inline, _BLOCK.sub(block, html_text))
