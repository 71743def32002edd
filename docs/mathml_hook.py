r"""MkDocs hook for this site: its equations typeset as MathML at build time (no script, no network).

``pymdownx.arithmatex`` (``generic: true``, mkdocs.yml) marks the math of the pages and of the
docstrings mkdocstrings renders: inline ``$...$`` or ``\(...\)`` becomes
``<span class="arithmatex">\(...\)</span>``, display ``$$...$$`` becomes
``<div class="arithmatex">\[...\]</div>``. Once a page is HTML (``on_page_content``), this replaces
each mark by the MathML that latex2mathml makes of it; browsers render MathML Core themselves.
A display formula's ``\tag{N}`` becomes its equation number "(N)", set to its right.

A formula that latex2mathml cannot read, or reads into something broken (an unknown command,
unbalanced braces, a fraction or a script without its argument, an ``&`` outside an environment
that aligns), is a warning naming the page and the formula, so ``mkdocs build --strict`` fails on
it; a non-strict build shows the formula as code. mkdocs.yml loads this file (``hooks:``);
``exclude_docs`` keeps it out of the site.
"""

from __future__ import annotations

import html
import logging
import re
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

from latex2mathml.converter import convert_to_element

log = logging.getLogger("mkdocs.hooks.mathml")

INLINE = re.compile(r'<span class="arithmatex">\\\((.*?)\\\)</span>', re.S)
DISPLAY = re.compile(r'<div class="arithmatex">\\\[(.*?)\\\]</div>', re.S)
TAG = re.compile(r"\\tag\*?\{([^{}]*)\}")
# MathML elements with a fixed number of children: fewer means latex2mathml dropped an argument.
ARITY = {"mfrac": 2, "msub": 2, "msup": 2, "msubsup": 3, "mover": 2, "munder": 2, "munderover": 3, "mroot": 2}
NAME = re.compile(r"[A-Za-z]{2,}")  # an operator name: sin, exp, sgn, diag, tr
OPENING = {"(", "[", "&#x00028;", "&#x0005B;"}
SOLIDUS = {"/", "&#x0002F;"}  # an ordinary in TeX (m/s^2), an infix operator with spaces in MathML
BARS = {"|", "&#x0007C;", "&#x02016;"}  # \lvert, \rvert, \lVert, \rVert, \| without \left/\right
THIN = "0.1667em"


def _opens(node: ElementTree.Element) -> bool:
    while len(node):
        node = node[0]
    return node.tag == "mo" and (node.text or "").strip() in OPENING


def _space_operator_names(element: ElementTree.Element) -> None:
    r"""Thin spaces around operator names, as TeX sets them ("2 cos q", "eps sgn(S)"), none around "/".

    latex2mathml makes ``\cos`` an ``<mi>`` and ``\operatorname{sgn}`` an ``<mo>``, which MathML Core
    spaces as a letter (none) or as an unknown operator (a thick space before a parenthesis).

    A bar written without ``\left``/``\right`` (``\lvert s_j \rvert``) is an operator latex2mathml
    cannot tell opening from closing; it gets no spaces and keeps its size, as TeX's delimiters do.
    """
    for node in element.iter("mo"):
        text = (node.text or "").strip()
        if text in SOLIDUS or (text in BARS and node.get("fence") != "true"):
            node.set("lspace", "0")
            node.set("rspace", "0")
        if text in BARS and node.get("fence") != "true":
            node.set("stretchy", "false")
    for parent in list(element.iter()):
        if parent.tag in ARITY:
            continue
        for node in reversed(list(parent)):
            if len(node) or node.tag not in ("mi", "mo") or not NAME.fullmatch(node.text or ""):
                continue
            if node.get("movablelimits") or node.get("mathvariant"):
                continue
            node.tag = "mi"
            children = list(parent)
            i = children.index(node)
            if i + 1 < len(children) and not _opens(children[i + 1]) and children[i + 1].tag != "mspace":
                parent.insert(i + 1, ElementTree.Element("mspace", width=THIN))
            if i > 0 and children[i - 1].tag not in ("mo", "mspace"):
                parent.insert(i, ElementTree.Element("mspace", width=THIN))


class MathError(ValueError):
    """A formula that does not make sound MathML; the message says why."""


def _check_braces(latex: str) -> None:
    depth = 0
    for token in re.findall(r"\\.|[{}]", latex, flags=re.S):
        if token == "{":
            depth += 1
        elif token == "}":
            depth -= 1
            if depth < 0:
                raise MathError("a '}' closes no '{'")
    if depth:
        raise MathError(f"{depth} '{{' never closed")


def to_mathml(latex: str, *, display: bool = False) -> str:
    r"""MathML markup (one ``<math>`` element) of one TeX formula.

    Args:
        latex: The formula, without its delimiters (``$``, ``\(``, ``$$``).
        display: A display (block) formula, else inline.

    Returns:
        The ``<math>`` element as HTML text.

    Raises:
        MathError: The formula does not make sound MathML (the message says why).
    """
    _check_braces(latex)
    try:
        element = convert_to_element(latex, display="block" if display else "inline")
    except Exception as exc:  # latex2mathml's errors share no base class
        detail = f": {exc}" if str(exc) else ""
        raise MathError(f"latex2mathml cannot read it ({type(exc).__name__}{detail})") from exc
    for node in element.iter():
        if node.tag in ARITY and len(node) != ARITY[node.tag]:
            raise MathError(f"<{node.tag}> has {len(node)} of its {ARITY[node.tag]} arguments")
        if "\\" in (node.text or ""):
            raise MathError(f"unknown command {node.text}")
    _space_operator_names(element)
    # latex2mathml leaves its characters as entity text; converter.convert unescapes the same way.
    markup = html.unescape(ElementTree.tostring(element, encoding="unicode"))
    try:
        ElementTree.fromstring(markup)
    except ElementTree.ParseError as exc:
        raise MathError(f"malformed MathML ({exc}; an '&' outside an aligning environment?)") from exc
    return markup


def _display(latex: str) -> str:
    tags = TAG.findall(latex)
    if len(tags) > 1:
        raise MathError(f"{len(tags)} \\tag in one display formula (write one formula per $$ block)")
    math = to_mathml(TAG.sub("", latex), display=True)
    number = f'<span class="math-tag">({html.escape(tags[0])})</span>' if tags else ""
    return f'<div class="arithmatex math-display">{math}{number}</div>'


def typeset(text: str, where: str) -> str:
    """Replace arithmatex's marks in HTML text by MathML; warn, naming ``where``, for a bad formula."""

    def replace(match: re.Match[str], *, display: bool) -> str:
        latex = html.unescape(match.group(1)).strip()
        try:
            return _display(latex) if display else f'<span class="arithmatex">{to_mathml(latex)}</span>'
        except MathError as exc:
            delimiters = ("$$", "$$") if display else ("$", "$")
            log.warning("%s: cannot typeset %s%s%s: %s", where, delimiters[0], latex, delimiters[1], exc)
            return f"<code>{html.escape(latex)}</code>"

    text = DISPLAY.sub(lambda m: replace(m, display=True), text)
    return INLINE.sub(lambda m: replace(m, display=False), text)


def on_page_content(content: str, /, *, page: Any, config: Any, **kwargs: Any) -> str:
    """MkDocs event: typeset the page's math (its Markdown and the docstrings rendered into it)."""
    return typeset(content, f"{Path(config['docs_dir']).name}/{page.file.src_uri}")
