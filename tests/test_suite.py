"""The suite's own bookkeeping (tests/conftest.py): every test named slow for `make test-fast`,
and every module named in the parallel run's tables, exists."""

from __future__ import annotations

import ast
from pathlib import Path

import conftest

TESTS = Path(__file__).parent


def _functions(module: str) -> set[str]:
    tree = ast.parse((TESTS / module).read_text(encoding="utf-8"))
    return {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)}


def test_every_slow_test_and_module_exists():
    for entry in (*conftest.SLOW_TESTS, *conftest.LONG_SINGLE):
        module, name = entry.split("::")
        assert name in _functions(module), entry
    for module in (*conftest.SLOW_MODULES, *conftest.LONGEST_FIRST, *conftest.SPLIT, *conftest.CHEAP):
        assert (TESTS / module).is_file(), module
