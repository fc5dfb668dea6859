"""The format registries (``flexquant.io``): one entry makes a format that
is checked before a run, written, read back and listed in the command
line's help."""

from __future__ import annotations

import pytest
from flexquant import io
from flexquant.cli import build_parser
from flexquant.errors import InvalidParameterError


def _write_lines(data, path):
    path.write_text("\n".join(str(x) for x in data))


def _read_lines(path):
    return [float(x) for x in path.read_text().splitlines()]


LINES = io.Formats(
    "a list of numbers",
    [
        io.Format(
            ".lines",
            "one number a line",
            "numbers",
            f"{__name__}:_write_lines",
            f"{__name__}:_read_lines",
        )
    ],
)


def test_a_format_is_one_entry_checked_written_and_read(tmp_path):
    path = LINES.write([1.5, 2.0], tmp_path / "x.lines")
    assert LINES.read(path) == [1.5, 2.0]
    assert LINES.describe() == ".lines (numbers)"
    with pytest.raises(InvalidParameterError, match=r"`out`.*a list of numbers: one of \.lines"):
        LINES.check(tmp_path / "x.txt", "out")


def test_a_format_needing_a_missing_module_says_what_to_install(tmp_path):
    fmt = io.Format(".q", "q", "q", f"{__name__}:_write_lines", needs="no_such_module_q")
    with pytest.raises(InvalidParameterError, match=r"pip install 'flexquant\[no_such_module_q\]'"):
        io.Formats("q data", [fmt]).check(tmp_path / "x.q")


def test_a_format_without_a_reader_is_refused_by_name(tmp_path):
    with pytest.raises(InvalidParameterError, match=r"\.nc files of a result are not read"):
        io.RESULTS.read(tmp_path / "r.nc")


def _help(*command: str) -> str:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return " ".join(sub.choices[command[0]].format_help().split())


@pytest.mark.parametrize(("command", "registry"), [("simulate", io.RESULTS), ("sweep", io.FRAMES)])
def test_the_command_line_lists_every_format_of_its_registry(command, registry):
    text = _help(command)
    for ext, fmt in registry.items():
        assert f"{ext} ({fmt.brief})" in text, ext
