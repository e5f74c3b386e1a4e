"""Where commands write what they make (Hydra job folders, sweep studies, reports): ``outputs/`` under the
folder a command runs in, or ``$CG_OUTPUT_DIR``."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

OUTPUT_ENV = "CG_OUTPUT_DIR"


def output_root() -> Path:
    return Path(os.environ.get(OUTPUT_ENV) or "outputs")


def write_atomically(path: Path, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, fsync it, then rename it over ``path``: whoever reads
    ``path`` (a later run after a Ctrl-C, a crash or a full disk among them) finds the old file whole or the new
    one, never part of one. Raises ``OSError`` as the system does; callers say which setting names the folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle = tempfile.NamedTemporaryFile(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp", delete=False)
    try:
        with handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(handle.name, path)
    except BaseException:
        Path(handle.name).unlink(missing_ok=True)
        raise
