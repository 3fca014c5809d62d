"""replicate.processes.start_method: fork only where no other thread could hold a lock."""

import subprocess
import sys

import pytest

CHECK = """
import threading
from replicate.processes import start_method
{setup}
print(start_method())
"""


@pytest.mark.parametrize("setup, expected", [
    ("", "fork"),                                                       # a fresh process
    ("import pyarrow", "fork"),                                         # jemalloc's purger is fork-safe
    ("threading.Thread(target=threading.Event().wait, daemon=True).start()", "spawn"),
])
def test_start_method(setup, expected):
    r = subprocess.run([sys.executable, "-c", CHECK.format(setup=setup)], capture_output=True, text=True,
                       env={"OPENBLAS_NUM_THREADS": "1", "PATH": ""})
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == expected
