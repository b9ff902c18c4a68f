"""Shared fixtures: the repository's paths, a simulated demonstration made by
``grasp sim``, and the ``grasp`` command (the grasp-cli wheel's binary, run by ``grasp._cli``)."""

from __future__ import annotations

import json
import pathlib

import pytest

import grasp
from grasp import _cli

ROOT = pathlib.Path(__file__).resolve().parents[2]
GOLDEN = ROOT / "crates" / "grasp-track" / "tests" / "data"


def run_cli(*args: str) -> int:
    """``grasp ARGS`` through ``grasp._cli`` (the binary, its output on this process's
    stdout and stderr); its exit code."""
    return _cli.main(["grasp", *map(str, args)])


@pytest.fixture(scope="session")
def demo(tmp_path_factory) -> pathlib.Path:
    """A simulated dinner-table demonstration (frames.jsonl, truth.json) and what
    ``grasp learn`` writes from it (learned/)."""
    d = tmp_path_factory.mktemp("demo")
    assert run_cli("sim", "--out", d, "--actions", "3", "--seed", "4") == 0
    assert run_cli("learn", d / "frames.jsonl", "--out", d / "learned", "--quiet") == 0
    return d


def report_without_timing(report: dict) -> dict:
    """The report less what differs from run to run (seconds) or by caller (input label)."""
    r = json.loads(json.dumps(report))
    extra = r["extra"]
    extra.pop("seconds")
    for i in extra["inputs"]:
        i.pop("input")
    return r
