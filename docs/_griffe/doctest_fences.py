"""A griffe extension for the API pages: render symse3's docstrings as Markdown faithfully.

The docstrings are written for ``pytest --doctest-modules`` and for ``help()``: prose, bare
doctest blocks (``>>>`` lines with their output, ended by a blank line) and reST roles such as
``:func:`to_pin```. Markdown would read ``>>>`` as nested block quotes and ``[...]`` in doctest
output as link references, so before mkdocstrings renders a docstring this extension

* wraps every bare doctest block in a ```` ```pycon ```` fence (blocks already inside a fence are
  left alone),
* turns reST roles (``:func:``, ``:class:``, ``:meth:``, ``:mod:``, ``:attr:``, ``:data:``,
  ``:obj:``) into inline code,
* keeps reST simple tables (``====  ====`` borders) as preformatted text,
* turns a reST literal-block marker (a paragraph ending in ``::`` followed by an indented block)
  into a colon and a fenced block,
* makes a mention of a documentation page (``docs/robot.md``, ``docs/control.md#limits``) a link
  to it (the API pages are one folder down: ``../robot.md``).

It changes only what the documentation site shows; the source and its doctests are untouched.
Loaded from ``mkdocs.yml`` (``extensions: [docs/_griffe/doctest_fences.py]``).
"""

from __future__ import annotations

import re

import griffe

_TABLE_BORDER = re.compile(r"^\s*=+(\s+=+)+\s*$")
_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|attr|data|obj|exc):`~?([^`]+)`")
#: "docs/<page>.md" or "docs/<page>.md#anchor", not inside code or an existing link
_PAGE = re.compile(r"(?<!\]\()(?<![`\[/\w])docs/([\w/-]+\.md(?:#[\w-]+)?)")


def _prose(line: str) -> str:
    """A prose line with its reST roles as code and its page mentions as links (outside its
    inline code spans)."""
    parts = re.split(r"(`+[^`]*`+)", _ROLE.sub(r"`\1`", line))
    return "".join(p if p.startswith("`") else _PAGE.sub(r"[docs/\1](../\1)", p) for p in parts)


def _fence(lines, i, out, lang, trailing_blank):
    """Append the block starting at lines[i] (until a blank line) to out as a fenced ``lang``
    block at its indentation; return the index after the block."""
    pad = " " * _indent(lines[i])
    block = []
    while i < len(lines) and lines[i].strip():
        block.append(lines[i][len(pad):] if lines[i].startswith(pad) else lines[i])
        i += 1
    if out and out[-1].strip():
        out.append("")
    out += [pad + "```" + lang, *[pad + b for b in block], pad + "```"]
    if trailing_blank:
        out.append("")
    return i


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip(" "))


def fence(text: str) -> str:
    """Return ``text`` with bare doctest blocks fenced and reST roles turned into code."""
    lines = text.splitlines()
    out: list[str] = []
    in_fence = False
    i = 0
    while i < len(lines):
        line = lines[i]
        stripped = line.strip()
        if stripped.startswith(("```", "~~~")):
            in_fence = not in_fence
            out.append(line)
            i += 1
            continue
        if in_fence:
            out.append(line)
            i += 1
            continue
        if _TABLE_BORDER.match(line):
            # reST simple table: keep its layout in a text block (until a blank line).
            i = _fence(lines, i, out, "text", trailing_blank=True)
            continue
        if stripped.startswith(">>>"):
            i = _fence(lines, i, out, "pycon", trailing_blank=False)
            continue
        if stripped.endswith("::") and not stripped.startswith("..") and i + 1 < len(lines):
            # reST literal block: "text::", blank line(s), an indented block.
            j = i + 1
            while j < len(lines) and not lines[j].strip():
                j += 1
            base = _indent(line)
            if j < len(lines) and _indent(lines[j]) > base:
                head = line.rstrip()[:-1]  # "Examples::" -> "Examples:"
                out += [_prose(head), ""]
                block_indent = _indent(lines[j])
                block = []
                k = j
                while k < len(lines) and (not lines[k].strip() or _indent(lines[k]) > base):
                    block.append(lines[k][block_indent:])
                    k += 1
                while block and not block[-1].strip():
                    block.pop()
                pad = " " * base
                out += [pad + "```text", *[pad + b if b else "" for b in block], pad + "```", ""]
                i = k
                continue
        out.append(_prose(line))
        i += 1
    return "\n".join(out)


class DoctestFences(griffe.Extension):
    """Apply :func:`fence` to the docstring of every object griffe loads."""

    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:  # noqa: D102
        if obj.docstring is not None:
            obj.docstring.value = fence(obj.docstring.value)
