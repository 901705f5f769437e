"""Shared paths: the repository, and the command-line binary the Python
results are compared with (VSPHERE_BIN, or target/release/vsphere, which
`make test` builds before it runs this suite)."""

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "datasets" / "scenarios"
CALIB = ROOT / "calib"
BOARD = ROOT / "datasets" / "boards" / "paper-3x3.toml"


@pytest.fixture(scope="session")
def cli() -> Path:
    path = Path(os.environ.get("VSPHERE_BIN", ROOT / "target" / "release" / "vsphere"))
    if not path.is_file():
        pytest.fail(f"{path}: the vsphere binary is missing; run `cargo build --release` first")
    return path
