"""Shared fixtures: the FMUs are built once per test session into a temporary folder,
so the tests exercise the build itself and never a stale build/fmus/."""

import pytest

from fmus.build import FMUS, build_all


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmus")
    build_all(out)
    return out


@pytest.fixture(scope="session")
def fmu_paths(fmu_dir):
    """model name -> path of the built .fmu"""
    return {m: fmu_dir / f"{m}.fmu" for m in FMUS}
