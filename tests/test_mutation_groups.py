"""mutation/groups.toml stays runnable and complete: every module of the package is in a
group of `make mutation` or named as unmutated with a reason; every file, function and
test a group names exists; every listed function is one mutmut mutates."""

from __future__ import annotations

import ast
import importlib.util
import sys
import tomllib

import pytest

from .conftest import ROOT

GROUPS = ROOT / "mutation" / "groups.toml"


def _run_module():
    spec = importlib.util.spec_from_file_location("mutation_run", ROOT / "mutation" / "run.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def groups():
    return _run_module().load_groups()  # also refuses a function in two groups


def _functions(path):
    """``{name: decorators}`` of the top-level functions and class methods of a file."""
    out = {}
    for node in ast.parse((ROOT / path).read_text()).body:
        if isinstance(node, ast.FunctionDef):
            out[node.name] = [ast.unparse(d) for d in node.decorator_list]
        elif isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    out[f"{node.name}.{item.name}"] = [ast.unparse(d)
                                                       for d in item.decorator_list]
    return out


def test_every_module_is_in_a_group_or_named_as_unmutated(groups):
    unmutated = tomllib.loads(GROUPS.read_text())["unmutated"]
    grouped = {f for g in groups for f in g.files}
    modules = {str(p.relative_to(ROOT)) for p in (ROOT / "src" / "smcsq").rglob("*.py")}
    assert modules - grouped - set(unmutated) == set()
    assert set(unmutated) <= modules and not set(unmutated) & grouped
    assert all(reason.strip() for reason in unmutated.values())


def test_each_group_names_existing_files_functions_and_tests(groups):
    for g in groups:
        assert g.note.strip(), g.name
        for path in g.files:
            assert (ROOT / path).is_file(), (g.name, path)
        for path, names in g.functions.items():
            assert path in g.files, (g.name, path)
            found = _functions(path)
            for name in names:
                assert name in found, (g.name, path, name)
                # mutmut mutates undecorated functions (and static and class methods).
                assert set(found[name]) <= {"staticmethod", "classmethod"}, (g.name, name)
        wanted = {f for names in g.functions.values() for f in names}
        if g.critical and g.critical != ["*"] and wanted:
            assert set(g.critical) <= wanted, g.name
        tests = [t for k, t in enumerate(g.tests) if t != "--deselect"
                 and (k == 0 or g.tests[k - 1] != "--deselect")]
        for test in [*tests, *(g.tests[k + 1] for k, t in enumerate(g.tests)
                               if t == "--deselect")]:
            file, _, name = test.partition("::")
            assert (ROOT / file).is_file(), (g.name, test)
            if name:
                assert f"def {name}(" in (ROOT / file).read_text(), (g.name, test)


def test_a_reuse_run_keeps_the_kills_mutmut_forgot():
    """mutmut 3.8 resets every result when a group's tests change; a --reuse run tests
    only the mutants it names, so the others, reported "not checked", keep an earlier
    kill -- but not an earlier survival, and a fresh result always wins."""
    keep = _run_module().keep_earlier_kills
    status = {"a": "not checked", "b": "not checked", "c": "survived", "d": "killed",
              "e": "not checked"}
    previous = {"a": "killed", "b": "survived", "c": "killed", "d": "survived",
                "e": "timeout"}
    assert keep(status, previous) == {"a": "killed", "b": "not checked", "c": "survived",
                                      "d": "killed", "e": "timeout"}
    assert keep(status, {}) == status
