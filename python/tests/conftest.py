"""Shared fixtures of the dbp Python tests: the source tree, the bundled ARC frame, the CLIs.

ctest runs these with PYTHONPATH at the build's python/ directory and DBP_SOURCE_DIR, DBP_CLI and
DBP_SIM_CLI set (python/CMakeLists.txt)."""
import os
import pathlib
import subprocess

import numpy as np
import pytest

import dbp

SOURCE_DIR = pathlib.Path(os.environ.get("DBP_SOURCE_DIR", pathlib.Path(__file__).parents[2]))
ARC = SOURCE_DIR / "fixtures" / "examples" / "arc-bin"
ARC_SCALE = 0.0001  # metres per unit of the ARC PNGs (fixtures/examples/arc-bin/README.md)
ARC_ROI = (150, 80, 500, 470)


def tool(name):
    """A CLI's path from ctest's environment; empty when the build has no such tool."""
    path = os.environ.get(name)
    if path is None:
        pytest.fail(f"{name} is not set: run the tests through ctest (python/CMakeLists.txt)")
    if not path:
        pytest.skip(f"the build has no {name} (DBP_BUILD_TOOLS=OFF or DBP_BUILD_SIM=OFF)")
    return path


@pytest.fixture(scope="session")
def cli():
    return tool("DBP_CLI")


@pytest.fixture(scope="session")
def sim_cli():
    return tool("DBP_SIM_CLI")


@pytest.fixture(scope="session")
def arc():
    """The ARC frame as the library's loaders read it: depth and background in metres (float32),
    intrinsics."""
    return {
        "depth": dbp.load_depth(ARC / "depth.png", ARC_SCALE),
        "background": dbp.load_depth(ARC / "background.png", ARC_SCALE),
        "intrinsics": dbp.load_intrinsics(ARC / "intrinsics.txt"),
        "K": np.loadtxt(ARC / "intrinsics.txt"),
    }


def run_cli(args, expect=None):
    """Runs a CLI, returns (exit status, stdout, stderr)."""
    p = subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=120)
    if expect is not None:
        assert p.returncode == expect, p.stderr
    return p.returncode, p.stdout, p.stderr
