"""What machine a result was measured on (benchmarks and reports record it)."""

from __future__ import annotations

import os
import platform

import numpy as np


def describe() -> str:
    """CPU model and count, Python and numpy versions."""
    model = platform.processor() or platform.machine()
    try:
        with open('/proc/cpuinfo') as fh:
            for line in fh:
                if line.startswith('model name'):
                    model = line.split(':', 1)[1].strip()
                    break
    except OSError:
        pass
    return (f'{model} ({os.cpu_count()} CPUs), Python {platform.python_version()}, '
            f'numpy {np.__version__}')
