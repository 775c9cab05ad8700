"""Fixtures of the deadend package's tests (run by deploy/test.sh in the venv that
deploy/setup.sh builds at .deps/deadend-python)."""

import os
import pathlib
import shutil

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def rollout_bin() -> pathlib.Path:
    """The Rust rollout of the parity test (common/examples/rollout.rs), built by the
    test command's `cargo test --examples`; DEADEND_ROLLOUT names it elsewhere."""
    named = os.environ.get("DEADEND_ROLLOUT")
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    for path in [named, target / "debug" / "examples" / "rollout"]:
        if path and pathlib.Path(path).is_file():
            return pathlib.Path(path)
    if os.environ.get("CI"):
        pytest.fail("the Rust rollout example is not built: run `cargo build -p deadend-common --example rollout`")
    pytest.skip("the Rust rollout example is not built (cargo build -p deadend-common --example rollout)")


@pytest.fixture(scope="session")
def eval_bin() -> pathlib.Path:
    """The `deadend-eval` binary the Rust tests build (its integration tests run it);
    DEADEND_EVAL names it elsewhere."""
    named = os.environ.get("DEADEND_EVAL")
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    for path in [named, target / "debug" / "deadend-eval"]:
        if path and pathlib.Path(path).is_file():
            return pathlib.Path(path)
    if os.environ.get("CI"):
        pytest.fail("deadend-eval is not built: run `cargo build -p deadend-eval`")
    pytest.skip("deadend-eval is not built (cargo build -p deadend-eval)")
