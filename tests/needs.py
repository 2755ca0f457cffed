"""What a test needs from the machine: optional modules and programs.

On a user's machine a missing optional tool skips the test; under CI (CI=true) it
fails it, so that a green CI never hides a check that did not run."""

import importlib
import os
import shutil

import pytest


def _missing(what):
    if os.environ.get("CI") == "true":
        pytest.fail(f"{what}, which CI must have (CI=true)")
    pytest.skip(what)


def module(name, why=""):
    """The imported module ``name``, else skip (fail under CI)."""
    try:
        return importlib.import_module(name)
    except ImportError as e:
        _missing(f"{name} cannot be imported ({e}){': ' + why if why else ''}")


def program(*names):
    """The path of the first of ``names`` on PATH, else skip (fail under CI)."""
    for name in names:
        path = shutil.which(name)
        if path:
            return path
    _missing(f"none of {', '.join(names)} is on PATH")


def file(path, what):
    """``path`` if it is a file, else skip (fail under CI); ``what`` names it."""
    if path and os.path.isfile(path):
        return path
    _missing(f"{what} ({path}) is not there")
