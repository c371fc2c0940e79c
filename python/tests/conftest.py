"""Shared helpers of the Python tests."""

import os
import pathlib
import shutil

import pytest

#: the repository root (python/tests/ -> ../..)
ROOT = pathlib.Path(__file__).resolve().parents[2]


def snapshot(name: str) -> str:
    """The body of one of the Rust diagnostics snapshots (tests/integration/snapshots)."""
    text = (ROOT / "tests" / "integration" / "snapshots" / f"integration__diagnostics__{name}.snap").read_text()
    # front matter: ---\n...\n---\n, then the rendered diagnostic
    body = text.split("---\n", 2)[2]
    return body.rstrip()


def hal_cli():
    """The `hal` binary: $HAL_BIN, else the repository's target/release/hal, else on PATH."""
    for candidate in (os.environ.get("HAL_BIN"), ROOT / "target" / "release" / "hal", shutil.which("hal")):
        if candidate and pathlib.Path(candidate).is_file() and os.access(candidate, os.X_OK):
            return str(candidate)
    return None


@pytest.fixture
def cli():
    path = hal_cli()
    if path is None:
        pytest.skip("the hal CLI is not built (cargo build --release, or set HAL_BIN)")
    return path


@pytest.fixture
def scene_dict():
    import json

    return json.loads((ROOT / "examples" / "scene.json").read_text())
