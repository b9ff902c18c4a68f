"""Type stubs of the Rust extension ``grasp._native`` (use the ``grasp`` package instead)."""

from os import PathLike
from typing import Any, List, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

class PddlError(ValueError):
    """A PDDL text that does not parse or check; ``file``/``line``/``col`` locate it."""

    file: Optional[str]
    line: Optional[int]
    col: Optional[int]

class Unsolvable(RuntimeError):
    """The planner proved the problem has no plan."""

class LimitReached(RuntimeError):
    """The planner stopped at its limit of states or seconds."""

class OCSort:
    """OC-SORT (the reference, row for row) with boxmot's ``OcSort.update`` layout.

    ``update(dets)``, or boxmot's ``update(dets, img)`` (``img`` and ``embs`` ignored):
    ``dets`` (N, 6) ``[x1, y1, x2, y2, score, class]``, N at most 4,096; returns (M, 8)
    float64 ``[x1, y1, x2, y2, id, score, class, det_index]``, ids from 0.
    """

    def __init__(
        self,
        det_thresh: float = 0.3,
        max_age: int = 30,
        min_hits: int = 3,
        iou_threshold: float = 0.3,
        delta_t: int = 3,
        inertia: float = 0.2,
        use_byte: bool = False,
        per_class: bool = False,
        min_conf: float = 0.1,
        asso_func: str = "iou",
    ) -> None: ...
    @property
    def frame_count(self) -> int: ...
    def update(
        self, dets: npt.ArrayLike, img: Optional[object] = None, embs: Optional[object] = None
    ) -> npt.NDArray[np.float64]: ...

class LearnResult:
    domain: str
    problem: str
    ontology_json: str
    report_json: str
    warnings: List[str]
    def write(self, out: Union[str, PathLike[str]]) -> List[str]: ...

class Learner:
    def __init__(
        self,
        options: str = "{}",
        format: str = "auto",
        fps: Optional[float] = None,
        lenient: bool = False,
        layers: Optional[str] = None,
        config: Optional[str] = None,
        name: str = "grasp",
        label: str = "<frames>",
    ) -> None: ...
    def push_line(self, line: bytes) -> List[str]: ...
    def push(self, frame: Any) -> List[str]: ...
    @property
    def frames(self) -> int: ...
    def finish(self) -> LearnResult: ...

def learn_file(
    path: Union[str, PathLike[str]],
    options: str = "{}",
    format: str = "auto",
    fps: Optional[float] = None,
    lenient: bool = False,
    layers: Optional[str] = None,
    config: Optional[str] = None,
    name: str = "grasp",
) -> LearnResult: ...
def default_config() -> str: ...

class Domain:
    """A parsed and checked PDDL domain; ``str()`` is its PDDL text."""

    @property
    def name(self) -> str: ...
    @property
    def requirements(self) -> List[str]: ...
    @property
    def types(self) -> List[Tuple[str, str]]: ...
    @property
    def predicates(self) -> List[Tuple[str, List[Tuple[str, str]]]]: ...
    @property
    def actions(self) -> List[str]: ...
    @property
    def warnings(self) -> List[str]: ...

class Problem:
    """A parsed PDDL problem; ``str()`` is its PDDL text."""

    @property
    def name(self) -> str: ...
    @property
    def domain(self) -> str: ...
    @property
    def objects(self) -> List[Tuple[str, str]]: ...
    @property
    def init(self) -> List[str]: ...
    @property
    def goal(self) -> List[str]: ...

def parse_domain(text: str, file: Optional[str] = None) -> Domain: ...
def parse_problem(text: str, file: Optional[str] = None) -> Problem: ...
def read_domain(path: Union[str, PathLike[str]]) -> Domain: ...
def read_problem(path: Union[str, PathLike[str]]) -> Problem: ...
def plan(
    domain: Domain,
    problem: Problem,
    optimal: bool = False,
    time_limit: float = 120.0,
    max_expansions: int = 2000000,
) -> List[Tuple[str, List[str]]]: ...
def eval_actions(
    truths: List[str], reports: List[str], truth_labels: List[str], report_labels: List[str]
) -> str: ...
def eval_domain(learned: Domain, reference: Domain) -> str: ...
def cli_main(args: List[str]) -> int: ...
