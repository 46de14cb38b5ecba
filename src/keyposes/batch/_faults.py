"""Test-only fault injection into batch workers: the test suite kills a real worker process the
way a native crash or the OOM killer would, and checks that the run records it and goes on.

Nothing happens unless the environment variable :data:`FAULTS_ENV` is set, which only the tests
do: a JSON mapping of file names to a fault (``segv``, ``exit``, ``raise``, ``hang``,
``sleep:SECONDS``), applied in the worker before the clip is read.
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

__all__ = ["FAULTS_ENV", "inject"]

FAULTS_ENV = "_KEYPOSES_BATCH_TEST_FAULTS"


def inject(path: str) -> None:
    """Apply the fault the tests set for ``path``'s file name, if any."""
    spec = os.environ.get(FAULTS_ENV)
    if not spec:
        return
    fault = json.loads(spec).get(Path(path).name)
    if fault == "segv":
        os.kill(os.getpid(), signal.SIGSEGV)
    elif fault == "exit":
        os._exit(3)
    elif fault == "raise":
        raise RuntimeError("injected fault")
    elif fault == "hang":
        time.sleep(3600)
    elif isinstance(fault, str) and fault.startswith("sleep:"):
        time.sleep(float(fault.split(":", 1)[1]))
