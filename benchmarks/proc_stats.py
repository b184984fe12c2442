"""CPU time of processes from /proc, and latency percentiles, for the benchmarks."""
from __future__ import annotations

from collections.abc import Sequence
import os
from pathlib import Path

import numpy as np


def cpu_seconds(pid: int) -> float:
    """The utime + stime of a process (all its threads), in seconds."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def percentiles_ms(seconds: Sequence[float]) -> dict[str, float]:
    """p50, p99 and max of latencies given in seconds, in milliseconds."""
    ms = np.asarray(seconds) * 1e3
    if ms.size == 0:                 # nothing measured: say so, not a traceback
        return {'n': 0, 'p50_ms': float('nan'), 'p99_ms': float('nan'), 'max_ms': float('nan')}
    return {'n': int(ms.size), 'p50_ms': float(np.percentile(ms, 50)),
            'p99_ms': float(np.percentile(ms, 99)), 'max_ms': float(ms.max())}
