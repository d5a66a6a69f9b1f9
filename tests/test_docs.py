"""The generated documents in the repository match the code that generates them."""

from __future__ import annotations

from pathlib import Path

from milrig import config
from milrig.io import config_doc

REPO = Path(__file__).resolve().parents[1]


def test_config_reference_is_current():
    """docs/config.md is `milrig config --doc`: regenerate it when a key changes."""
    assert (REPO / "docs" / "config.md").read_text() == config_doc.markdown_table() + "\n"


def test_every_schema_key_is_documented_with_unit_and_default():
    text = (REPO / "docs" / "config.md").read_text()
    for key in config.SCHEMA:
        line = next(ln for ln in text.splitlines() if ln.startswith(f"| `{key.path}` |"))
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert len(cells) == 6, f"{key.path}: the row has {len(cells)} cells"
        assert cells[1], f"{key.path}: no unit"
        assert cells[2].startswith("`"), f"{key.path}: no default"
        assert cells[4], f"{key.path}: no meaning"
        assert cells[5], f"{key.path}: no source (datasheet, paper, calibrated, estimate, ...)"


def test_config_reference_has_no_escaped_pipes():
    """`milrig config --doc` prints no literal \\| (|e2| is written abs(e2))."""
    text = config_doc.markdown_table()
    assert "\\|" not in text
    assert "abs(e2)" in text


def test_no_citations_of_documents_the_repository_does_not_have():
    """The code and docs cite the paper's sections and the repository's docs, never a
    specification that is not in the repository."""
    import re

    bad = []
    for folder in ("src", "docs", "tests", "benchmarks"):
        for p in (REPO / folder).rglob("*"):
            if p.suffix not in (".py", ".md", ".c", ".h", ".toml") or not p.is_file() \
                    or p == Path(__file__).resolve():
                continue
            for i, ln in enumerate(p.read_text(encoding="utf-8", errors="replace").splitlines()):
                if re.search(r"\bSPEC\b|SPEC\.md|SPEC §", ln):
                    bad.append(f"{p.relative_to(REPO)}:{i + 1}")
    bad += [f"README.md:{i + 1}" for i, ln in enumerate((REPO / "README.md").read_text().splitlines())
            if re.search(r"\bSPEC\b", ln)]
    assert not bad, bad


def test_compare_tables_in_the_docs_are_the_command_output():
    """README.md and docs/compensator.md embed docs/compare/compare.md (`make compare-docs`),
    and that result covers every compensator kind of the registry."""
    from milrig.comparison import compare
    from milrig.control import registry

    result = (REPO / "docs" / "compare" / "compare.md").read_text()
    table = compare.summary(result)
    for doc in ("README.md", "docs/compensator.md"):
        assert compare.embedded((REPO / doc).read_text()) == table, doc
    rows = {ln.split("|")[1].strip().split(" ")[0] for ln in table.splitlines() if ln.startswith("| ")}
    missing = set(registry.KINDS) - rows
    assert not missing, f"docs/compare/compare.md lacks {sorted(missing)}: run `make compare-docs`"


def test_no_merge_conflict_markers_left_in_the_repository():
    import subprocess

    try:
        files = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True,
                               check=True, timeout=60).stdout.split()
    except (OSError, subprocess.SubprocessError):
        files = [str(p.relative_to(REPO)) for p in REPO.rglob("*.md")]
    bad = []
    for name in files:
        if not name.endswith((".md", ".py", ".toml", ".c", ".h", ".txt", "Makefile")):
            continue
        try:
            lines = (REPO / name).read_text(encoding="utf-8").splitlines()
        except (OSError, UnicodeDecodeError):
            continue
        bad += [f"{name}:{i + 1}" for i, ln in enumerate(lines)
                if ln.startswith(("<<<<<<< ", ">>>>>>> ")) or ln == "======="]
    assert not bad, bad


def test_the_config_reference_is_the_schema():
    """docs/config.md is `milrig config --doc` of this milrig (regenerate it when a key changes)."""
    text = (REPO / "docs" / "config.md").read_text(encoding="utf-8")
    assert text.strip() == config_doc.markdown_table().strip()
