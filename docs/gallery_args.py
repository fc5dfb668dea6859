"""Command-line arguments of the gallery's executed examples (conf.py names it).

The examples write their files beside the working directory by default; when
the site is built they write to a scratch folder instead, so that a build
leaves the source tree as it was.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

SCRATCH = Path(tempfile.mkdtemp(prefix="flexquant-gallery-"))


def reset_argv(gallery_conf: dict[str, Any], script_vars: dict[str, Any]) -> list[str]:
    """``sys.argv[1:]`` for the example ``script_vars["src_file"]``."""
    name = Path(script_vars["src_file"]).stem
    if name == "paper_reproduction":
        return [str(SCRATCH / "out")]
    if name == "certified_region":
        return ["--out", str(SCRATCH / f"{name}.png")]
    return []
