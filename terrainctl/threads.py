"""One BLAS/OpenMP thread for the fits' small dense problems.

An SVD of an n x 7 Jacobian per iteration, QRs per fold, a gradient-boosting fit on a few
thousand rows: spread over threads on a 2-core machine shared with other work, these run several
to 60x slower than on one thread (measured in terramechanics.estimate and diagnose), so the
estimators cap the thread pools while they run.
"""

from __future__ import annotations

from typing import Any


def single_thread(user_api: str | None = "blas") -> Any:
    """Context manager limiting the thread pools of ``user_api`` ("blas", "openmp" or None for
    all) to one thread. threadpoolctl caps only libraries already loaded: import the library
    (e.g. sklearn.ensemble for its OpenMP runtime) before entering."""
    from threadpoolctl import threadpool_limits
    return threadpool_limits(limits=1, user_api=user_api)
