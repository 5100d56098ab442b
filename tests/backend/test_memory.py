"""The server's malloc settings: large freed blocks go back to the OS (glibc)."""

import platform
import subprocess
import sys

import pytest

# Big blocks between small long-lived ones (as a request's buffers sit between the app's
# objects): once the big ones are freed, how much of them is still resident?
PROBE = """
import sys
import numpy as np
from backend.observability.memory import return_freed_memory

def rss_kib():
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1])

if sys.argv[1] == "tuned":
    assert return_freed_memory()
big, small = [], []
for _ in range(3):  # after the first round glibc's own threshold has risen above 3 MiB
    for _ in range(40):
        big.append(np.ones((3 << 20) // 8))
        small.append(np.ones(200))
    before_free = rss_kib()
    big.clear()
print(before_free - rss_kib(), before_free)
"""


def released_kib(mode: str) -> tuple[int, int]:
    run = subprocess.run(
        [sys.executable, "-c", PROBE, mode], capture_output=True, text=True, check=True
    )
    released, resident = map(int, run.stdout.split())
    return released, resident


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="glibc's mallopt only")
def test_freed_large_blocks_leave_the_process() -> None:
    released, _ = released_kib("tuned")
    assert released > 100_000  # of the ~120 MiB freed
    default_released, _ = released_kib("default")
    assert default_released < released / 4  # without the setting they stay: the check can fail
