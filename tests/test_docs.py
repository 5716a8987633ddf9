"""The reference pages cannot drift from the code: docs/system_keys.md lists every key of
the schema with today's default and accepted range; docs/glossary.md defines every column
of observables.csv and every word of the end-of-run printout; README stays one page, its
test command is the one .ci/run runs, and the relative links of README and docs/ resolve;
REPORT's claims table keeps short cells, each linked to its section."""

import dataclasses
import importlib.util
import re
from pathlib import Path

import pytest

from mdwrinkle.config.fields import accepted_words
from mdwrinkle.config.schema import SECTIONS, default_system, table_fields, table_of
from mdwrinkle.model.terms.registry import parameters_of, term_names
from mdwrinkle.runner.files import OBSERVABLE_COLUMNS

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
REGENERATE = "rerun: .venv/bin/python docs/make_system_keys.py"


def generator():
    spec = importlib.util.spec_from_file_location("make_system_keys", DOCS / "make_system_keys.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def schema_rows():
    """``(key, default, accepted)`` of every key a system file takes."""
    defaults = default_system()
    for section in SECTIONS:
        table = getattr(defaults, section)
        values = table_of(table)
        for name, spec in table_fields(table).items():
            yield f"{section}.{name}", values.get(name), accepted_words(spec.metadata)
    for term in term_names():
        for spec in dataclasses.fields(parameters_of(term)):
            if "doc" in spec.metadata:
                yield f"model.extra.{term}.{spec.name}", spec.default, accepted_words(spec.metadata)


def test_system_keys_page_lists_every_key_with_its_default_and_range():
    page = (DOCS / "system_keys.md").read_text(encoding="utf-8")
    rows = {line.split("|")[1].strip(): line for line in page.splitlines() if line.startswith("| `")}
    keys = list(schema_rows())
    assert len(keys) > 40
    for key, default, accepted in keys:
        assert f"`{key}`" in rows, f"docs/system_keys.md lacks {key}; {REGENERATE}"
        cells = [cell.strip() for cell in rows[f"`{key}`"].split(" | ")]
        assert cells[1] == f"`{repr(default)}`".replace("|", "\\|"), f"{key}: default; {REGENERATE}"
        assert cells[2] == accepted.replace("|", "\\|"), f"{key}: accepted range; {REGENERATE}"
    listed = set(rows) - {f"`{key}`" for key, _, _ in keys}
    assert not listed, f"docs/system_keys.md lists keys the schema does not have: {listed}; {REGENERATE}"


def test_system_keys_generator_lists_every_key():
    page = generator().page()
    assert all(f"| `{key}` |" in page for key, _, _ in schema_rows())


def test_glossary_defines_every_observables_column():
    glossary = (DOCS / "glossary.md").read_text(encoding="utf-8")
    missing = [name for name in OBSERVABLE_COLUMNS if f"`{name}`" not in glossary]
    assert not missing, f"docs/glossary.md does not define the columns {missing}"


#: The words of ``mdwrinkle run``'s header and end-of-run printout (mdwrinkle.cli.run).
PRINTOUT_WORDS = ("a look", "strain between looks", "status", "first generation", "second generation",
                  "breakdown", "first generation life", "linear stability", "conventions",
                  "V pairing", "symmetry breaking", "dt", "scheme", "engine", "platform",
                  "already complete", "onset threshold", "mode n", "amplitude", "growing_mode",
                  "defect measure", "work", "reading", "fold_family")


@pytest.mark.parametrize("word", PRINTOUT_WORDS)
def test_glossary_defines_the_printouts_words(word):
    glossary = (DOCS / "glossary.md").read_text(encoding="utf-8")
    assert f"**{word}**" in glossary, f"docs/glossary.md does not define {word!r}"


def test_readme_is_one_page_and_its_test_command_is_the_ci_one():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(readme.splitlines()) <= 150
    first_block = readme.split("```bash", 1)[1].split("```", 1)[0]
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    install = re.search(r'pip install -q (-e "\.\[test\]")', ci).group(1)
    test = re.search(r"^\.venv/bin/python -m pytest.*$", ci, re.M).group(0).strip()
    assert f"pip install {install}" in first_block and test in first_block
    assert "mdwrinkle run" in first_block


def markdown_files():
    return [ROOT / "README.md", ROOT / "analysis" / "REPORT.md", *sorted(DOCS.glob("*.md"))]


@pytest.mark.parametrize("page", markdown_files(), ids=lambda p: p.name)
def test_relative_links_resolve(page):
    text = page.read_text(encoding="utf-8")
    broken = []
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue
        path = target.split("#", 1)[0]
        if path and not (page.parent / path).exists():
            broken.append(target)
    assert not broken, f"{page.name}: links to missing files {broken}"


def test_report_claims_table_cells_are_short_and_linked():
    report = (ROOT / "analysis" / "REPORT.md").read_text(encoding="utf-8")
    table = report.split("## The claims", 1)[1].split("\n\n", 2)[1]
    rows = [line for line in table.splitlines() if line.startswith("| **C")]
    assert len(rows) >= 6
    anchors = {heading_anchor(h) for h in re.findall(r"^#+ (.+)$", report, re.M)}
    for line in rows:
        cells = [cell.strip() for cell in line.strip("|").split(" | ")]
        for cell in cells:
            words = len(re.sub(r"\]\([^)]*\)", "]", cell).split())
            assert words <= 45, f"claims table cell of {words} words: {cell[:60]}..."
        links = re.findall(r"\]\(#([^)]+)\)", line)
        assert links, f"claims row without a link to its section: {cells[0][:40]}"
        assert set(links) <= anchors, f"links to missing sections: {set(links) - anchors}"


def heading_anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces as hyphens."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")
