r"""The site's equations (issue 21): TeX in the pages and docstrings, MathML made at build time.

``docs/mathml_hook.py`` turns what ``pymdownx.arithmatex`` marks (``$...$``, ``\(...\)``,
``$$...$$``) into ``<math>`` elements; a formula that does not typeset is a warning naming its page,
so the strict build fails on it. These tests run the hook on fragments and on the paper page through
the site's own Markdown configuration, and build one tiny site (about a second) to see the strict
build fail on a bad formula and load nothing from the network.
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
import os
import re
import subprocess
import sys
from pathlib import Path
from types import ModuleType
from xml.etree import ElementTree

import markdown
import pytest
import yaml  # mkdocs depends on PyYAML

ROOT = Path(__file__).resolve().parents[1]
HOOK = ROOT / "docs" / "mathml_hook.py"
MATHML = "{http://www.w3.org/1998/Math/MathML}"
# The paper page's numbered equations (docs/paper.md): each is a display formula with its \tag.
PAPER_NUMBERS = (1, 2, 3, 6, 8, 10, 17, 18, 19, 20, 21, 22, 23, 34)


def _hook() -> ModuleType:
    spec = importlib.util.spec_from_file_location("mathml_hook", HOOK)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


hook = _hook()


def _site_config() -> dict:
    return yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))


def _arithmatex_options() -> dict:
    for entry in _site_config()["markdown_extensions"]:
        if isinstance(entry, dict) and "pymdownx.arithmatex" in entry:
            return entry["pymdownx.arithmatex"]
    raise AssertionError("mkdocs.yml's markdown_extensions lack pymdownx.arithmatex")


def _html(text: str) -> str:
    """Markdown to HTML with the site's arithmatex options (as mkdocs and mkdocstrings do)."""
    md = markdown.Markdown(
        extensions=["pymdownx.arithmatex", "tables"],
        extension_configs={"pymdownx.arithmatex": _arithmatex_options()},
    )
    return md.convert(text)


def _maths(html: str) -> list[ElementTree.Element]:
    """Every <math> element of the HTML, parsed as XML (so each must be well formed)."""
    return [ElementTree.fromstring(m) for m in re.findall(r"<math\b.*?</math>", html, flags=re.S)]


def test_site_config_loads_the_hook_and_generic_arithmatex():
    config = _site_config()
    assert "docs/mathml_hook.py" in config["hooks"]
    assert _arithmatex_options().get("generic") is True, "the hook reads arithmatex's generic output"
    assert "*.py" in config["exclude_docs"], "the hook is part of the build, not a page"


def test_inline_and_display_math_become_mathml(caplog):
    fragment = (
        "The error $e = q_m - q$ and \\(\\dot S = U_{eq} - U\\), not `$code$`.\n\n"
        "$$\n\\dot W = \\eta_1\\, S\\, Q^\\top \\tag{17}\n$$\n\n"
        "$$\nx = \\frac{a}{b} < 2\n$$\n"
    )
    with caplog.at_level(logging.WARNING):
        html = hook.typeset(_html(fragment), "docs/x.md")
    assert caplog.records == []
    maths = _maths(html)
    assert [m.get("display") for m in maths] == ["inline", "inline", "block", "block"]
    assert 'arithmatex">\\(' not in html and "\\[" not in html, "a mark left untypeset"
    assert "<code>$code$</code>" in html, "code spans keep their dollars"
    # e = q_m - q: e, =, q with subscript m, minus, q
    first = [el.tag.removeprefix(MATHML) for el in maths[0].iter()]
    assert first == ["math", "mrow", "mi", "mo", "msub", "mi", "mi", "mo", "mi"]
    # The tag is the equation's number next to it, not part of the formula.
    number = re.search(r'<div class="arithmatex math-display"><math[^>]*>.*?</math>(.*?)</div>', html, re.S)
    assert number and number.group(1) == '<span class="math-tag">(17)</span>'
    assert "tag" not in ElementTree.tostring(maths[2], encoding="unicode")
    assert maths[3].find(f".//{MATHML}mfrac") is not None
    assert "&#x0003C;" in html, "a '<' in a formula is an entity, not markup"


def test_operator_names_get_thin_spaces_and_the_solidus_none():
    math = hook.to_mathml(r"2 l_1 \cos q_2 + \varepsilon \operatorname{sgn}(S) + 9.8\ \mathrm{m/s^2}")
    tree = ElementTree.fromstring(math)
    tags = [(el.tag.removeprefix(MATHML), el.text, el.get("width")) for el in tree.iter()]
    cos = tags.index(("mi", "cos", None))
    assert tags[cos - 1] == ("mspace", None, "0.1667em") and tags[cos + 1] == ("mspace", None, "0.1667em")
    sgn = tags.index(("mi", "sgn", None))
    assert tags[sgn - 1][0] == "mspace" and tags[sgn + 1][0] == "mo", "no space between sgn and its '('"
    solidus = [el for el in tree.iter(f"{MATHML}mo") if el.text == "/"]
    assert [(el.get("lspace"), el.get("rspace")) for el in solidus] == [("0", "0")]
    bars = ElementTree.fromstring(hook.to_mathml(r"\lvert S_j \rvert < \phi_j")).iter(f"{MATHML}mo")
    spacing = [(el.text, el.get("lspace"), el.get("rspace"), el.get("stretchy")) for el in bars]
    assert spacing == [("|", "0", "0", "false"), ("|", "0", "0", "false"), ("<", None, None, None)]


@pytest.mark.parametrize(
    ("formula", "reason"),
    [
        (r"$\frac{a}$", "<mfrac> has 1 of its 2 arguments"),
        (r"$x^$", "latex2mathml cannot read it (MissingSuperScriptOrSubscriptError)"),
        (r"$\sgn x$", "unknown command \\sgn"),
        (r"${a + b$", "1 '{' never closed"),
        (r"$a} + b$", "a '}' closes no '{'"),
        (r"$a & b$", "malformed MathML"),
        ("$$\na = b \\tag{1} \\\\ c = d \\tag{2}\n$$", "2 \\tag in one display formula"),
    ],
)
def test_a_bad_formula_warns_naming_the_page_and_stays_visible_as_code(caplog, formula, reason):
    text = f"Before.\n\n{formula}\n\nAfter.\n" if formula.startswith("$$") else f"Before {formula} after.\n"
    with caplog.at_level(logging.WARNING, logger="mkdocs.hooks.mathml"):
        html = hook.typeset(_html(text), "docs/some/page.md")
    [record] = caplog.records
    message = record.getMessage()
    latex = formula.strip("$").strip()
    assert message.startswith("docs/some/page.md: cannot typeset "), message
    assert latex in message and reason in message, message
    assert "<math" not in html and "<code>" in html


def _tiny_site(tmp_path: Path, page: str) -> subprocess.CompletedProcess[str]:
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "index.md").write_text("# Home\n\nInline $a^2 + b^2 = c^2$.\n\n$$\nS = \\dot e \\tag{2}\n$$\n")
    (docs / "bad.md").write_text(page)
    config = {
        "site_name": "t",
        "docs_dir": "docs",
        "site_dir": str(tmp_path / "site"),
        "nav": ["index.md", "bad.md"],
        "use_directory_urls": False,
        "hooks": [str(HOOK)],
        "theme": {"name": "mkdocs", "highlightjs": False},  # its only CDN script, unrelated to math
        "markdown_extensions": [{"pymdownx.arithmatex": _arithmatex_options()}],
    }
    (tmp_path / "mkdocs.yml").write_text(yaml.safe_dump(config))
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    return subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(tmp_path / "mkdocs.yml")],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
        env=env,
    )


def test_the_strict_build_fails_on_a_bad_formula_naming_its_page(tmp_path):
    proc = _tiny_site(tmp_path, "# Bad\n\nThe law $U = \\frac{W}$ here.\n")
    assert proc.returncode != 0
    assert "docs/bad.md: cannot typeset $U = \\frac{W}$: <mfrac> has 1 of its 2 arguments" in proc.stderr
    assert "Aborted with 1 warnings in strict mode" in proc.stdout + proc.stderr


def test_the_built_pages_carry_mathml_and_load_nothing_from_the_network(tmp_path):
    page = "# Fine\n\n$$\n\\dot \\varepsilon = \\eta_5 \\lVert S \\rVert_1 \\tag{22}\n$$\n"
    proc = _tiny_site(tmp_path, page)
    assert proc.returncode == 0, proc.stderr
    for name, count in (("index.html", 2), ("bad.html", 1)):
        html = (tmp_path / "site" / name).read_text(encoding="utf-8")
        assert len(_maths(html)) == count, name
        assert 'arithmatex">\\' not in html
        remote = re.findall(r"<(?:script|link)\b[^>]*(?:src|href)=[\"']?(?:https?:)?//[^>]*>", html)
        assert remote == [], f"{name} loads from the network: {remote}"
        assert not re.search(r"mathjax|katex", html, flags=re.I)
    assert '<span class="math-tag">(22)</span>' in (tmp_path / "site" / "bad.html").read_text()


def test_the_site_loads_no_script_or_style_from_the_network():
    """No CDN in the theme or the config: math needs no script at all."""
    config = _site_config()
    assert config["theme"].get("font") is False
    for key in ("extra_javascript", "extra_css"):
        remote = [entry for entry in config.get(key, []) if "://" in str(entry)]
        assert remote == [], f"{key} loads from the network: {remote}"


def test_the_paper_page_writes_its_equations_as_math_and_every_one_typesets(caplog):
    source = (ROOT / "docs" / "paper.md").read_text(encoding="utf-8")
    assert "```text" not in source, "an equation left as a plain-text block"
    displays = re.findall(r"^\$\$\n(.*?)\n\$\$$", source, flags=re.S | re.M)
    numbers = [int(n) for d in displays for n in re.findall(r"\\tag\{(\d+)\}", d)]
    assert numbers == list(PAPER_NUMBERS), "the paper's numbered equations, in order, each with its number"
    assert len(re.findall(r"(?<![\\$])\$(?!\$)[^$\n]+\$", source)) > 80, "inline math in the text"
    with caplog.at_level(logging.WARNING, logger="mkdocs.hooks.mathml"):
        html = hook.typeset(_html(source), "docs/paper.md")
    assert [r.getMessage() for r in caplog.records] == []
    assert len(_maths(html)) > 100
    assert re.findall(r'<span class="math-tag">\((\d+)\)</span>', html) == [str(n) for n in PAPER_NUMBERS]


# The controllers' docstrings (rendered in docs/api/controllers.md): their display equations and tags.
CONTROLLER_TAGS = {
    "smnn": {"2", "10, 21", "17", "18", "19", "20", "22"},
    "rbf": {"8"},
    "computed_torque": {"34"},
    "weighted": {"17", "21", "22"},
}
# Every controller module: each has equations in its docstrings.
MATH_MODULES = [
    *("base", "computed_torque", "pd_gravity", "smnn", "rbf"),
    *("smc", "weighted", "practical", "slotine_li"),
]


def _docstrings(module: ModuleType) -> dict[str, str]:
    """Docstrings of the module and of what it defines (classes, functions, their methods)."""
    import inspect

    docs = {module.__name__: module.__doc__ or ""}
    for name, obj in vars(module).items():
        if getattr(obj, "__module__", None) != module.__name__:
            continue
        docs[f"{module.__name__}.{name}"] = obj.__doc__ or ""
        if inspect.isclass(obj):
            for attr, member in vars(obj).items():
                member = getattr(member, "fget", member)
                if callable(member) and member.__doc__:
                    docs[f"{module.__name__}.{name}.{attr}"] = member.__doc__
    return docs


@pytest.mark.parametrize("name", MATH_MODULES)
def test_the_controllers_docstrings_typeset_and_read_as_plain_text(caplog, name):
    import inspect

    module = importlib.import_module(f"smnn_pin.controllers.{name}")
    tags: set[str] = set()
    maths = 0
    for where, doc in _docstrings(module).items():
        # A non-raw docstring would have turned \tau, \frac, \bar into a tab, a form feed, a backspace.
        assert not re.search(r"[\t\x08\x0b\x0c\r]", doc), f"{where}: a TeX backslash was read as an escape"
        with caplog.at_level(logging.WARNING, logger="mkdocs.hooks.mathml"):
            html = hook.typeset(_html(inspect.cleandoc(doc)), where)
        tags |= set(re.findall(r'<span class="math-tag">\((.*?)\)</span>', html))
        maths += len(_maths(html))
    assert [r.getMessage() for r in caplog.records] == []
    assert maths > 0, f"{name}: no equation typeset"
    assert tags >= CONTROLLER_TAGS.get(name, set()), f"{name}: numbered equations missing"
