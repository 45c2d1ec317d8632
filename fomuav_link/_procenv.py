"""The environment of the processes fomuav starts (private): ``fomuav run``'s children and the
worker processes of ``fomuav sweep``.

One rule: one BLAS/OpenMP thread a process, unless the user set a count. Our processes work on
arrays of a few dozen numbers, where no BLAS routine runs threaded, while numpy's OpenBLAS
starts a pool of threads at import in every process: measured here, 0.12 s of CPU for each of
the thirteen processes of the main job, all at start-up, on two cores.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Mapping

__all__ = ["THREAD_COUNT_VARIABLES", "child_environment", "children_environment"]

#: the thread-count variables of OpenBLAS, OpenMP (and so numpy builds on MKL or BLIS)
THREAD_COUNT_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")


def child_environment(base: Mapping[str, str] | None = None) -> dict[str, str]:
    """``base`` (default ``os.environ``) with every unset :data:`THREAD_COUNT_VARIABLES` set to 1."""
    env = dict(os.environ if base is None else base)
    for name in THREAD_COUNT_VARIABLES:
        env.setdefault(name, "1")
    return env


@contextlib.contextmanager
def children_environment() -> Iterator[None]:
    """Within the block, ``os.environ`` is :func:`child_environment` (for process pools, which
    pass no environment of their own to the processes they spawn); restored after."""
    added = {name: value for name, value in child_environment().items() if name not in os.environ}
    os.environ.update(added)
    try:
        yield
    finally:
        for name in added:
            os.environ.pop(name, None)
