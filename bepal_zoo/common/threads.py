"""One knob for the compute threads of a process: torch's intra-op pool and numpy's BLAS pool.

``torch.set_num_threads`` leaves numpy's OpenBLAS alone, and OpenBLAS starts one thread per core that
spins after each call. Where several processes share the cores (data-parallel workers, parallel runs)
those spinning threads take the other processes' cores: two lockstep workers on this 2-core machine
collected their rollouts at half speed until BLAS was limited too.
"""

from __future__ import annotations

import torch as th
from threadpoolctl import threadpool_limits


def set_num_threads(num_threads: int) -> None:
    """Use ``num_threads`` threads for torch and for numpy's BLAS in this process."""
    if num_threads < 1:
        raise ValueError(f"num_threads must be at least 1, got {num_threads}")
    th.set_num_threads(num_threads)
    threadpool_limits(limits=num_threads, user_api="blas")
