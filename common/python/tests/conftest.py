"""Fixtures of the deadend package's tests (run by deploy/test.sh in the venv that
deploy/setup.sh builds at .deps/deadend-python)."""

import os
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]


def built_binary(variable: str, under_debug: str, build: str) -> pathlib.Path:
    """A binary the Rust build left: the path in `variable` when set, else
    `target/debug/<under_debug>`. Missing, it fails the test in CI (the test command
    builds it) and skips it elsewhere, saying `build`."""
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    for path in [os.environ.get(variable), target / "debug" / under_debug]:
        if path and pathlib.Path(path).is_file():
            return pathlib.Path(path)
    message = f"{under_debug} is not built: run `{build}` (or name it in {variable})"
    if os.environ.get("CI"):
        pytest.fail(message)
    pytest.skip(message)


@pytest.fixture(scope="session")
def rollout_bin() -> pathlib.Path:
    """The Rust rollout of the parity test (common/examples/rollout.rs), built by the
    test command's `cargo test --examples`."""
    return built_binary(
        "DEADEND_ROLLOUT", "examples/rollout", "cargo build -p deadend-common --example rollout"
    )


@pytest.fixture(scope="session")
def eval_bin() -> pathlib.Path:
    """The `deadend-eval` binary the Rust tests build (its integration tests run it)."""
    return built_binary("DEADEND_EVAL", "deadend-eval", "cargo build -p deadend-eval")
