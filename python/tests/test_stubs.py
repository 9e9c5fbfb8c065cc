"""The type stubs describe what the module has: the same public functions and classes, and the
same public properties and methods per class."""
import ast
import pathlib

import pytest

import dbp

if dbp.has_sim:
    import dbp.sim

PACKAGE = pathlib.Path(dbp.__file__).parent


def stub_names(path):
    """{function name: None, class name: (its public members, its bases)} of a stub file."""
    names = {}
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.FunctionDef):
            names[node.name] = None
        elif isinstance(node, ast.ClassDef):
            members = {item.name for item in node.body if isinstance(item, ast.FunctionDef)}
            members |= {item.target.id for item in node.body if isinstance(item, ast.AnnAssign)}
            bases = {b.id for b in node.bases if isinstance(b, ast.Name)}
            names[node.name] = ({m for m in members if not m.startswith("_")}, bases)
    return names


def public(obj):
    return {n for n in dir(obj) if not n.startswith("_")}


MODULES = [("dbp", "__init__.pyi")] + ([("dbp.sim", "sim.pyi")] if dbp.has_sim else [])


@pytest.mark.parametrize("name,stub", MODULES)
def test_stubs_match_the_module(name, stub):
    module = dbp if name == "dbp" else dbp.sim
    stubs = stub_names(PACKAGE / stub)
    declared = {n for n in stubs if not n.startswith("_")}
    runtime = {n for n in public(module) if callable(getattr(module, n))}
    assert declared == runtime
    base = stubs.get("_Options", (set(), set()))[0]
    for cls_name in declared:
        if stubs[cls_name] is None or issubclass(getattr(module, cls_name), BaseException):
            continue
        members, bases = stubs[cls_name]
        if "_Options" in bases:
            members = members | base
        assert members == public(getattr(module, cls_name)), cls_name
