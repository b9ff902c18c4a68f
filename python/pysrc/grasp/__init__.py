"""grasp in Python: GraSP-VLA's Phase I (a PDDL domain learned from one demonstration
through a continuous scene graph), OC-SORT, the PDDL planner and the scores of
``grasp eval``, over the Rust crates of the grasp workspace.

* :class:`Learner` / :func:`learn`: frames in the native JSON Lines contract (dicts or
  lines) in, grounded actions out as they are emitted, then the domain, problem,
  ontology and report that ``grasp learn`` writes.
* :class:`OCSort`: the OC-SORT port, with boxmot's ``OcSort.update`` array layout.
* :func:`parse_domain`, :func:`parse_problem`, :func:`plan`: PDDL with errors at
  file:line:col (:class:`PddlError`).
* :func:`eval_actions`, :func:`eval_domain`: as ``grasp eval``.

Bad input raises :class:`ValueError` with the message ``grasp`` prints (line, frame, field).
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

from . import _native
from ._native import (
    Domain,
    LimitReached,
    OCSort,
    PddlError,
    Problem,
    Unsolvable,
)

__version__: str = _native.__version__

__all__ = [
    "Domain",
    "LearnResult",
    "Learner",
    "LimitReached",
    "OCSort",
    "PddlError",
    "Problem",
    "Unsolvable",
    "default_config",
    "eval_actions",
    "eval_domain",
    "learn",
    "parse_domain",
    "parse_problem",
    "plan",
]

PathLike = Union[str, "os.PathLike[str]"]
Frame = Union[Mapping[str, Any], str, bytes]

#: Keys of :class:`Learner` and :func:`learn` that are not learning parameters but say how
#: to read the stream (``grasp learn``'s ``--format``, ``--fps``, ``--lenient``,
#: ``--layers``, ``--config``, ``--name``).
_READER_KEYS = ("format", "fps", "lenient", "layers", "config", "name")


def _json_default(o: Any) -> Any:
    # numpy arrays and scalars in the options become lists and numbers.
    if hasattr(o, "tolist"):
        return o.tolist()
    raise TypeError(f"{type(o).__name__} is not JSON serializable")


def _split(config: Dict[str, Any]) -> Tuple[str, Dict[str, Any]]:
    reader = {k: config.pop(k) for k in _READER_KEYS if k in config}
    for k in ("layers", "config"):
        if reader.get(k) is not None:
            reader[k] = os.fspath(reader[k])
    if "format" in reader:
        reader["format"] = str(reader["format"]).replace("_", "-")
    for k in ("mode", "tracker_grouping"):
        if isinstance(config.get(k), str):
            config[k] = config[k].replace("-", "_")
    if isinstance(config.get("agent_classes"), str):
        config["agent_classes"] = [c for c in config["agent_classes"].split(",") if c]
    return json.dumps(config, default=_json_default), reader


class LearnResult:
    """What ``grasp learn`` writes: ``domain`` and ``problem`` (PDDL text), ``ontology``
    and ``report`` (the JSON records as dicts), ``actions`` (the report's grounded actions),
    and the same texts as the files (``domain_text`` ... ``report_text``)."""

    def __init__(self, native: "_native.LearnResult") -> None:
        self._n = native
        self.domain: str = native.domain
        self.problem: str = native.problem
        self.ontology_text: str = native.ontology_json
        self.report_text: str = native.report_json
        self.ontology: Dict[str, Any] = json.loads(native.ontology_json)
        self.report: Dict[str, Any] = json.loads(native.report_json)
        self.warnings: List[str] = list(native.warnings)

    @property
    def actions(self) -> List[Dict[str, Any]]:
        """The grounded actions in order (the report's ``actions``)."""
        return self.report["actions"]

    def write(self, out: PathLike) -> List[str]:
        """Writes ``domain.pddl``, ``problem.pddl``, ``ontology.json`` and ``report.json``
        into ``out`` (created if missing), all or none; returns the paths."""
        return [os.fspath(p) for p in self._n.write(os.fspath(out))]

    def __repr__(self) -> str:
        return f"<grasp.LearnResult: {len(self.actions)} actions, {len(self.report['schemas'])} schemas>"


class Learner:
    """Phase I as a stream: :meth:`push` one frame at a time, :meth:`finish` at the end.

    ``config`` takes ``grasp learn``'s flag names with ``_`` for ``-`` (``alpha``,
    ``theta``, ``sigma``, ``zeta``, ``slack``, ``rel_threshold``, ``decay``,
    ``remove_below``, ``node_ttl``, ``agent_classes``, ``mode``, ``tracker_grouping``,
    ``tracker_det_thresh``, ``tracker_max_age``, ``tracker_min_hits``, QSR's
    ``qsr_rules`` ``"auto"``/``"paper"``/``"containers"``, ``reference_class``,
    ``holding_iou``, ``holding_cover``), the action model's (``paper``, ``lift`` ``"kind"``/``"class"``, ``from_place``
    ``"any"``/``"destination"``/``"observed"``, and the booleans ``mutex_deletes``,
    ``negative_preconditions``, ``agent_parameter``: the ``--no-...`` flags are
    ``...=False``) and the reader's (``format``, ``fps``, ``lenient``, ``layers``,
    ``config`` a TOML file, ``name``); unset ones keep the defaults of ``grasp learn``.
    An unknown key or a bad value raises :class:`ValueError`.
    """

    def __init__(self, **config: Any) -> None:
        options, reader = _split(dict(config))
        self._n = _native.Learner(options, **reader)

    def push(self, frame: Frame) -> List[Dict[str, Any]]:
        """Feeds one frame (a dict in the native contract, or its JSON line; a header line
        first is allowed). A dict is read straight into the reader's record, as its JSON
        line would read (numpy arrays and scalars taken as ``tolist()`` gives them; a NaN
        is a missing value, named by its field). Returns the actions emitted at this frame,
        as the records of ``grasp learn --actions-jsonl``. A bad frame raises
        :class:`ValueError` naming the line (frames pushed so far, from 1), frame and field,
        and ends the stream; a value ``json.dumps`` could not write raises ``TypeError`` and
        leaves the stream as it was."""
        if isinstance(frame, str):
            out = self._n.push_line(frame.encode())
        elif isinstance(frame, (bytes, bytearray)):
            out = self._n.push_line(bytes(frame))
        else:
            # Read straight into the reader's record, as json.dumps would write it.
            out = self._n.push(frame)
        return [json.loads(a) for a in out]

    @property
    def frames(self) -> int:
        """Frames learned from so far."""
        return self._n.frames

    def finish(self) -> LearnResult:
        """Ends the stream: the domain, problem, ontology and report."""
        return LearnResult(self._n.finish())


def learn(frames: Union[PathLike, Iterable[Frame]], **config: Any) -> LearnResult:
    """Learns from a whole stream: a path to a frames file (read in Rust, the GIL
    released), or an iterable of frames (dicts or JSON lines). ``config`` as for
    :class:`Learner`."""
    if isinstance(frames, (str, os.PathLike)):
        options, reader = _split(dict(config))
        return LearnResult(_native.learn_file(os.fspath(frames), options, **reader))
    learner = Learner(**config)
    for f in frames:
        learner.push(f)
    return learner.finish()


def default_config() -> str:
    """The default learning parameters as TOML (``grasp learn --print-config``)."""
    return _native.default_config()


def _is_text(s: str) -> bool:
    return "(" in s


def parse_domain(domain: Union[PathLike, Domain], file: Optional[str] = None) -> Domain:
    """Parses and checks a PDDL domain: its text, or a path to it. Errors raise
    :class:`PddlError` (a :class:`ValueError`) with ``file``, ``line`` and ``col``."""
    if isinstance(domain, Domain):
        return domain
    if isinstance(domain, str) and _is_text(domain):
        return _native.parse_domain(domain, file)
    return _native.read_domain(os.fspath(domain))


def parse_problem(problem: Union[PathLike, Problem], file: Optional[str] = None) -> Problem:
    """Parses a PDDL problem: its text, or a path to it (errors as :func:`parse_domain`)."""
    if isinstance(problem, Problem):
        return problem
    if isinstance(problem, str) and _is_text(problem):
        return _native.parse_problem(problem, file)
    return _native.read_problem(os.fspath(problem))


def plan(
    domain: Union[PathLike, Domain],
    problem: Union[PathLike, Problem],
    *,
    optimal: bool = False,
    time_limit: float = 120.0,
    max_expansions: int = 2_000_000,
) -> List[Tuple[str, List[str]]]:
    """A plan as ``[(action, [arg, ...]), ...]`` (``grasp plan``: greedy best-first with
    FF, or A* with h_max when ``optimal``). Raises :class:`Unsolvable` when the problem
    provably has none, :class:`LimitReached` at ``time_limit`` seconds or
    ``max_expansions`` states, :class:`PddlError` for invalid input."""
    return _native.plan(
        parse_domain(domain),
        parse_problem(problem),
        optimal=optimal,
        time_limit=time_limit,
        max_expansions=max_expansions,
    )


def _json_text(x: Any, what: str) -> Tuple[str, str]:
    """(text, label) of a JSON document given as a dict, a LearnResult, JSON text or a path."""
    if isinstance(x, LearnResult):
        return x.report_text, "<report>"
    if isinstance(x, Mapping):
        return json.dumps(x), f"<{what}>"
    if isinstance(x, str) and x.lstrip().startswith("{"):
        return x, f"<{what}>"
    path = os.fspath(x)
    with open(path, encoding="utf-8") as f:
        return f.read(), path


def eval_actions(truth: Any, report: Any) -> Dict[str, Any]:
    """Scores learned actions against the ground truth as ``grasp eval --truth --report
    --json``: TP / FP / FN and whether the whole sequence is right per demonstration, and
    the totals (precision, recall, action accuracy). Each of ``truth`` and ``report`` is a
    path, JSON text, a dict (a :class:`LearnResult` for ``report``), or a list of them
    paired by position."""
    ts = list(truth) if isinstance(truth, (list, tuple)) else [truth]
    rs = list(report) if isinstance(report, (list, tuple)) else [report]
    t = [_json_text(x, "truth") for x in ts]
    r = [_json_text(x, "report") for x in rs]
    out = _native.eval_actions([a for a, _ in t], [a for a, _ in r], [b for _, b in t], [b for _, b in r])
    return json.loads(out)


def eval_domain(reference: Union[PathLike, Domain], domain: Union[PathLike, Domain]) -> Dict[str, Any]:
    """Scores a learned domain against a reference as ``grasp eval --reference --domain
    --json``: TP / FP / FN per action and part, micro and macro precision and recall."""
    return json.loads(_native.eval_domain(parse_domain(domain), parse_domain(reference)))
