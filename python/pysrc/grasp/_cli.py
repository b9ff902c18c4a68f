"""The ``grasp`` command of the Python package: the same command line as the ``grasp``
binary (``grasp --help``), run inside this process."""

from __future__ import annotations

import sys
from typing import List, Optional

from . import _native


def main(argv: Optional[List[str]] = None) -> int:
    """Runs ``grasp`` with ``argv`` (default ``sys.argv``) and exits with its code."""
    args = list(sys.argv if argv is None else argv)
    args[0] = "grasp"
    sys.stdout.flush()
    code = _native.cli_main(args)
    if argv is None:
        sys.exit(code)
    return code


if __name__ == "__main__":
    main()
