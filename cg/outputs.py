"""Where commands write what they make (Hydra job folders, sweep studies, reports): ``outputs/`` under the
folder a command runs in, or ``$CG_OUTPUT_DIR``."""
from __future__ import annotations

import os
from pathlib import Path

OUTPUT_ENV = "CG_OUTPUT_DIR"


def output_root() -> Path:
    return Path(os.environ.get(OUTPUT_ENV) or "outputs")
