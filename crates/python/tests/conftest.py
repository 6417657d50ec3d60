"""Shared fixtures: the repository, the shared datasets, and the `vge` command line the images
are compared with (target/debug/vge, as `cargo test` builds it; VGE_BIN to use another)."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
from typing import Any

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]
DATASETS = REPO.parent / "shared" / "datasets"
ENGINE = REPO / "data" / "engine" / "engine.nhdr"


def _skip_or_fail(why: str) -> None:
    # Under CI nothing the tests need may be missing.
    if os.environ.get("CI"):
        pytest.fail(why)
    pytest.skip(why)


@pytest.fixture(scope="session")
def datasets() -> pathlib.Path:
    if not DATASETS.is_dir():
        _skip_or_fail(f"{DATASETS} is missing")
    return DATASETS


@pytest.fixture(scope="session")
def cli() -> pathlib.Path:
    exe = pathlib.Path(os.environ.get("VGE_BIN", REPO / "target" / "debug" / "vge"))
    if not exe.is_file():
        _skip_or_fail(f"{exe} is missing: build it with `cargo build -p vge`")
    return exe


def run_cli(exe: pathlib.Path, *args: str) -> "subprocess.CompletedProcess[str]":
    r = subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return r


def cli_json(exe: pathlib.Path, *args: str) -> Any:
    return json.loads(run_cli(exe, *args, "--json").stdout)
