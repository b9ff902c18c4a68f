"""Runs n-sam's SAM learner (safe action model learning, PyPI `n-sam`) on grasp's
demonstrations, for `grasp bench models`.

Usage: python sam_learn.py DIR

DIR holds `domain.pddl`, a domain skeleton (types, predicates, action signatures
with empty preconditions and effects), and for each demonstration `k` (0, 1, ...)
`problem_k.pddl` (its objects and initial state) and `trajectory_k.trajectory` (its
true states and action labels, in pddl_plus_parser's trajectory format). Writes the
learned domain to DIR/learned.pddl and SAM's report (per action: OK, NOT SAFE or
UNOBSERVED) as JSON to DIR/report.json. Exits non-zero with a message on standard
error when n-sam is missing or fails.
"""

import json
import logging
import sys
from pathlib import Path


def main() -> int:
    if len(sys.argv) != 2:
        print("usage: sam_learn.py DIR", file=sys.stderr)
        return 2
    work = Path(sys.argv[1])
    try:
        from pddl_plus_parser.lisp_parsers import DomainParser, ProblemParser, TrajectoryParser
        from sam_learning.learners import SAMLearner
    except ImportError as e:
        print(f"n-sam is not installed ({e}); run scripts/setup-python", file=sys.stderr)
        return 3
    logging.disable(logging.CRITICAL)
    domain = DomainParser(work / "domain.pddl", partial_parsing=True).parse_domain()
    observations = []
    k = 0
    while (work / f"trajectory_{k}.trajectory").exists():
        problem = ProblemParser(work / f"problem_{k}.pddl", domain).parse_problem()
        observations.append(
            TrajectoryParser(domain, problem).parse_trajectory(work / f"trajectory_{k}.trajectory")
        )
        k += 1
    if not observations:
        print(f"{work}: no trajectory_0.trajectory", file=sys.stderr)
        return 2
    learned, report = SAMLearner(domain).learn_action_model(observations)
    text = learned.to_pddl()
    # n-sam always declares :equality; grasp's reader refuses it, and it is only needed
    # when an inequality precondition was written (never here: no action has two
    # parameters of one type). Drop it when unused, keep it (and fail there) otherwise.
    if "(= " not in text and "(not (=" not in text:
        text = text.replace(" :equality", "", 1)
    (work / "learned.pddl").write_text(text)
    (work / "report.json").write_text(json.dumps(report, indent=1, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
