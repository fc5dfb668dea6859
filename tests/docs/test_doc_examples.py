"""Every Python code block of README.md and of the documentation's Markdown
pages runs as written, each pasted alone into a fresh script and run by a new
interpreter in an empty folder (so each must import what it uses, and guard
what starts processes with ``if __name__ == "__main__":``).

A block that cannot run so says why in an HTML comment on the line before
its fence, ``<!-- not run: the reason -->``; the reason must not be empty.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import flexquant
import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
PAGES = [p for p in PAGES if "_build" not in p.parts]
BLOCK = re.compile(r"(?:<!--\s*not run:(?P<why>[^>]*)-->\s*\n)?```python\n(?P<code>.*?)```", re.S)


def blocks() -> list[tuple[str, str, str | None]]:
    found = []
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for k, m in enumerate(BLOCK.finditer(text), start=1):
            line = text.count("\n", 0, m.start("code")) + 1
            why = m.group("why")
            found.append((f"{page.relative_to(ROOT)}:{line}#{k}", m.group("code"), why))
    return found


BLOCKS = blocks()


def test_the_pages_have_examples():
    names = {b[0].split(":")[0] for b in BLOCKS}
    assert "README.md" in names and len(BLOCKS) >= 10


def test_the_extractor_sees_a_marked_block():
    text = "<!-- not run: needs a GPU -->\n```python\nimport x\n```\n```python\nprint(1)\n```\n"
    found = [(m.group("code"), m.group("why")) for m in BLOCK.finditer(text)]
    assert found == [("import x\n", " needs a GPU "), ("print(1)\n", None)]


@pytest.mark.parametrize(("where", "code", "why"), BLOCKS, ids=[b[0] for b in BLOCKS])
def test_block_runs_as_a_script(where: str, code: str, why: str | None, tmp_path: Path) -> None:
    if why is not None:
        assert why.strip(), f"{where}: a block marked not run must say why"
        pytest.skip(f"{where} is marked not run: {why.strip()}")
    script = tmp_path / "example.py"
    script.write_text(code, encoding="utf-8")
    env = dict(os.environ, MPLBACKEND="Agg")
    # The flexquant these tests import, installed or not.
    env["PYTHONPATH"] = os.pathsep.join(
        [str(Path(flexquant.__file__).parents[1]), *filter(None, [env.get("PYTHONPATH")])]
    )
    proc = subprocess.run(
        [sys.executable, str(script)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, f"{where} failed:\n{proc.stderr[-3000:]}"
