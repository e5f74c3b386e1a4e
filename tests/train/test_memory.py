"""cg.train.memory: a job keeps the memory its steps free, unless the user tuned malloc themselves."""
from __future__ import annotations

import ctypes
import json
import subprocess
import sys

import pytest

import cg.train.memory
from cg.run import run
from cg.train.memory import keep_freed_memory
from tests.conftest import ROOT, compose_config

# a step's pattern through the C library's malloc, as torch's CPU allocator calls it: ten 3 MB blocks written,
# then all freed; the page faults of three such steps after a first, with or without the fix set first. Each
# count comes from a fresh process: after steps run with glibc's defaults, its threshold has already risen past
# 3 MB by itself, and a fix that set the wrong parameter would look as good as the right one.
STEPS = """
import ctypes, json, resource, sys
from cg.train.memory import keep_freed_memory

libc = ctypes.CDLL(None)
libc.malloc.restype, libc.malloc.argtypes, libc.free.argtypes = ctypes.c_void_p, [ctypes.c_size_t], [ctypes.c_void_p]

def faults(size=3 << 20):
    for step in range(4):
        if step == 1:
            start = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        blocks = [libc.malloc(size) for _ in range(10)]
        for block in blocks:
            ctypes.memset(block, 1, size)
        for block in reversed(blocks):
            libc.free(block)
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - start

kept = keep_freed_memory() if sys.argv[1] == "kept" else None
print(json.dumps({"kept": kept, "faults": faults()}))
"""


def test_the_blocks_a_step_frees_are_there_for_the_next_without_faulting_their_pages_in():
    if not hasattr(ctypes.CDLL(None), "mallopt"):
        pytest.skip("no mallopt in this C library")
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    counts = {}
    for setting in ("default", "kept"):
        done = subprocess.run([sys.executable, "-c", STEPS, setting], capture_output=True, text=True, env=env,
                              timeout=120)
        assert done.returncode == 0, done.stderr[-3000:]
        counts[setting] = json.loads(done.stdout.splitlines()[-1])
    assert counts["kept"]["kept"] is True
    # by default, each step faults its 30 MB (7,680 pages of 4 KB) back in
    assert counts["default"]["faults"] > 3 * 7000, counts
    assert counts["kept"]["faults"] < counts["default"]["faults"] / 20, counts


@pytest.mark.parametrize("variable, value", [("MALLOC_TRIM_THRESHOLD_", "0"), ("MALLOC_MMAP_THRESHOLD_", "65536"),
                                             ("GLIBC_TUNABLES", "glibc.malloc.trim_threshold=0")])
def test_a_users_own_malloc_settings_are_left_alone(variable, value, monkeypatch):
    monkeypatch.setenv(variable, value)
    monkeypatch.setattr(cg.train.memory.ctypes, "CDLL", lambda name: pytest.fail("mallopt was called"))
    assert keep_freed_memory() is False


def test_every_job_sets_it_before_its_run_starts(real_data, tracking_uri, tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(cg.train.memory, "keep_freed_memory", lambda: calls.append(True) or True)
    run(compose_config(["method=baseline", "encoder=vit"], tmp_path))
    assert calls == [True]
