"""Every LeafSystem of drake_eddy lives in its own file named after it and has a unit test file that
names it (issue 18: a bug in a system should fail a test of that system, not a number three layers up).

The classes are found by importing every module of the package and walking LeafSystem's subclasses, so a
system added later is held to the same rule."""

import importlib
import pkgutil
import re
from pathlib import Path

from pydrake.systems.framework import LeafSystem

import drake_eddy

TESTS = Path(__file__).resolve().parent


def _snake(name):
    return re.sub(r"(?<=[a-z0-9])(?=[A-Z])|(?<=[A-Z])(?=[A-Z][a-z])", "_", name).lower()


def _leaf_systems():
    for module in pkgutil.walk_packages(drake_eddy.__path__, "drake_eddy."):
        importlib.import_module(module.name)
    found, stack = {}, list(LeafSystem.__subclasses__())
    while stack:
        cls = stack.pop()
        stack.extend(cls.__subclasses__())
        if cls.__module__.startswith("drake_eddy."):
            found[cls.__name__] = cls
    return found


def test_the_walk_finds_the_systems():
    systems = _leaf_systems()
    assert {"WrenchController", "Allocator", "RunLogger", "CoilOverlay"} <= set(systems)  # the walk works


def test_one_leaf_system_per_file_named_after_it():
    misnamed = {name: cls.__module__ for name, cls in _leaf_systems().items()
                if cls.__module__.rsplit(".", 1)[-1] != _snake(name)}
    assert not misnamed, f"LeafSystems not in a file named after them: {misnamed}"


def test_every_leaf_system_is_named_by_its_tests():
    texts = {path.name: path.read_text() for path in TESTS.glob("test_*.py")}
    untested = [name for name in _leaf_systems()
                if not any(re.search(rf"\b{name}\b", text) for file, text in texts.items()
                           if file != Path(__file__).name)]
    assert not untested, f"LeafSystems that no test under tests/systems/ names: {sorted(untested)}"
