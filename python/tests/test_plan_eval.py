"""grasp.parse_domain / parse_problem / plan and grasp.eval_actions / eval_domain against
``grasp plan`` and ``grasp eval`` on the same files."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys
import sysconfig

import pytest

import grasp
from grasp import _cli
from conftest import ROOT, run_cli

REFERENCE = ROOT / "crates" / "grasp-sim" / "data" / "dinner_reference.pddl"

TINY = """(define (domain tiny) (:requirements :strips :typing)
  (:types thing)
  (:predicates (at ?x - thing) (done ?x - thing))
  (:action finish :parameters (?x - thing) :precondition (at ?x) :effect (done ?x)))"""


def tiny_problem(init: str) -> str:
    return f"(define (problem p) (:domain tiny) (:objects a - thing) (:init {init}) (:goal (done a)))"


def test_plan_is_the_cli_plan(demo, capfd):
    d, p = demo / "learned" / "domain.pddl", demo / "learned" / "problem.pddl"
    steps = grasp.plan(d, p)
    assert steps, "the learned problem has a plan"
    capfd.readouterr()
    assert run_cli("plan", "--domain", d, "--problem", p) == 0
    out = capfd.readouterr().out
    cli = [l for l in out.splitlines() if l.startswith("(")]
    assert [f"({' '.join([a, *args])})" for a, args in steps] == cli
    # Parsed objects, texts and paths are all accepted.
    dom, prob = grasp.parse_domain(d), grasp.parse_problem(p.read_text())
    assert grasp.plan(dom, prob, optimal=True)
    assert dom.name == prob.domain and dom.actions
    assert str(grasp.parse_domain(str(dom))) == str(dom)


def test_parse_errors_have_positions(tmp_path):
    with pytest.raises(grasp.PddlError) as e:
        grasp.parse_domain("(define (domain x)\n  (:predicates (p ?a)\n")
    assert e.value.line is not None and e.value.col is not None
    assert str(e.value).startswith(f"<input>:{e.value.line}:{e.value.col}:")
    bad = tmp_path / "bad.pddl"
    bad.write_text("(define (domain x)\n (:requirements :strips)\n (:action a :parameters () :precondition (q) :effect (r)))\n")
    with pytest.raises(grasp.PddlError) as e:
        grasp.parse_domain(bad)
    assert e.value.file == str(bad) and e.value.line == 3
    assert isinstance(e.value, ValueError)
    with pytest.raises(OSError):
        grasp.parse_domain(tmp_path / "missing.pddl")


def test_unsolvable_and_limits():
    with pytest.raises(grasp.Unsolvable):
        grasp.plan(TINY, tiny_problem(""))
    assert grasp.plan(TINY, tiny_problem("(at a)")) == [("finish", ["a"])]
    with pytest.raises(grasp.PddlError, match="the domain is `tiny`"):
        grasp.plan(TINY, tiny_problem("(at a)").replace("(:domain tiny)", "(:domain other)"))
    with pytest.raises(ValueError, match="time_limit"):
        grasp.plan(TINY, tiny_problem("(at a)"), time_limit=0)
    with pytest.raises(grasp.LimitReached):
        grasp.plan(TINY, tiny_problem("(at a)"), max_expansions=0)


def test_eval_actions_is_grasp_eval(demo, capfd):
    truth, report = demo / "truth.json", demo / "learned" / "report.json"
    s = grasp.eval_actions(truth, report)
    capfd.readouterr()
    assert run_cli("eval", "--truth", truth, "--report", report, "--json") == 0
    cli = json.loads(capfd.readouterr().out)
    assert s == cli
    assert s["total"]["tp"] >= 1
    # In memory: the result of learn, the truth as a dict.
    r = grasp.learn(demo / "frames.jsonl")
    s2 = grasp.eval_actions(json.loads(truth.read_text()), r)
    assert s2["total"] == cli["total"]
    with pytest.raises(ValueError, match="one truth per report"):
        grasp.eval_actions([truth, truth], [report])
    with pytest.raises(ValueError, match="not a ground truth"):
        grasp.eval_actions({"x": 1}, report)
    with pytest.raises(ValueError, match="<report>"):
        grasp.eval_actions(truth, {"version": 99})


def test_eval_domain_is_grasp_eval(demo, capfd):
    d = demo / "learned" / "domain.pddl"
    s = grasp.eval_domain(REFERENCE, d)
    capfd.readouterr()
    assert run_cli("eval", "--reference", REFERENCE, "--domain", d, "--json") == 0
    cli = json.loads(capfd.readouterr().out)
    assert s == cli[0]["score"]
    assert s["parts"]


def test_cli_entry_point_help_and_usage(capfd):
    assert run_cli("--help") == 0
    assert "learn" in capfd.readouterr().out
    assert run_cli("nope") == 2
    assert "nope" in capfd.readouterr().err


def test_the_grasp_command_is_installed_beside_the_package(capfd):
    # The grasp-cli wheel puts the binary in this environment's scripts folder, where
    # grasp._cli finds it (the extension itself links no command line).
    exe = pathlib.Path(_cli.executable())
    assert exe.parent == pathlib.Path(sysconfig.get_path("scripts"))
    assert subprocess.call([str(exe), "--help"]) == 0
    assert "learn" in capfd.readouterr().out
    # python -m grasp._cli runs it in the place of Python: its exit code and messages.
    assert subprocess.call([sys.executable, "-m", "grasp._cli", "nope"]) == 2
    assert "nope" in capfd.readouterr().err
