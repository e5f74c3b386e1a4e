"""Which machine a run ran on, as tags: enough to tell numerical drift between machines from a bug.

The same config and seed give bit-identical numbers on one machine; another CPU (or another build of torch,
oneDNN or MKL) may pick other kernels, whose float sums round differently.
"""
from __future__ import annotations

import functools
import platform
import re
from pathlib import Path

import torch

MACHINE_TAG = "cg.machine"  # one line naming the machine; cg.machine.* hold its parts
FIELDS = ("cpu", "cpu_capability", "torch", "onednn", "mkl", "device")


@functools.cache
def _build() -> dict[str, str]:
    config = torch.__config__.show()
    onednn = re.search(r"(?:MKL-DNN|oneDNN) v([\w.]+)", config)
    mkl = re.search(r"Math Kernel Library Version ([\w.]+)", config)
    return {"cpu": _cpu_model(), "cpu_capability": torch.backends.cpu.get_cpu_capability(),
            "torch": torch.__version__, "onednn": onednn.group(1) if onednn else "none",
            "mkl": mkl.group(1) if mkl else "none"}


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return " ".join(line.split(":", 1)[1].split())
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def machine_tags(device: str = "cpu") -> dict[str, str]:
    """``cg.machine.<field>`` for each of ``FIELDS``, ``cg.machine.threads``, and ``cg.machine``: all in one line."""
    parts = {**_build(), "device": device}
    return {**{f"{MACHINE_TAG}.{key}": value for key, value in parts.items()},
            f"{MACHINE_TAG}.threads": str(torch.get_num_threads()), MACHINE_TAG: describe(parts)}


def describe(parts: dict[str, str]) -> str:
    """``Intel(R) Xeon(R) Processor (AVX512), torch 2.14.1, oneDNN 3.12.0, MKL 2024.2, cpu``."""
    return (f"{parts['cpu']} ({parts['cpu_capability']}), torch {parts['torch']}, oneDNN {parts['onednn']}, "
            f"MKL {parts['mkl']}, {parts['device']}")
