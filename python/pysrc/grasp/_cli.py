"""The ``grasp`` command from Python: runs the ``grasp`` binary, the same command line
(``grasp --help``). The binary ships as its own wheel, ``grasp-cli`` (``python/grasp-cli``,
built by maturin from ``crates/grasp-cli``), which installs it into the environment's
scripts folder as ``grasp``; the extension ``grasp._native`` links the libraries only.
``python -m grasp._cli ARGS`` runs it too."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from typing import List, Optional


def executable() -> str:
    """The ``grasp`` binary: the one in this environment's scripts folder, else the first
    on ``PATH``. Raises :class:`FileNotFoundError` when neither has one."""
    name = "grasp.exe" if os.name == "nt" else "grasp"
    here = os.path.join(sysconfig.get_path("scripts"), name)
    if os.path.isfile(here) and os.access(here, os.X_OK):
        return here
    found = shutil.which(name)
    if found is None:
        raise FileNotFoundError(
            "the grasp command is not installed: pip install ./python/grasp-cli "
            "(the grasp-cli wheel, the grasp binary)"
        )
    return found


def main(argv: Optional[List[str]] = None) -> int:
    """Runs ``grasp`` with ``argv`` (default ``sys.argv``; its first item, the program
    name, is left out) and returns its exit code; with ``argv`` None, exits with it (on
    POSIX the binary replaces this process, as ``python -m ruff`` does: its exit code and
    Ctrl-C are the binary's own)."""
    args = list(sys.argv if argv is None else argv)
    exe = executable()
    sys.stdout.flush()
    sys.stderr.flush()
    if argv is None and os.name != "nt":
        os.execv(exe, [exe, *args[1:]])
    code = subprocess.call([exe, *args[1:]])
    if argv is None:
        sys.exit(code)
    return code


if __name__ == "__main__":
    main()
