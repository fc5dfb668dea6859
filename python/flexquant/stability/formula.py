"""A formula written once, in the notation the report prints, and evaluated
from that same text.

The notation is the one of the paper and REPRODUCTION.md: juxtaposition is a
product (``beta c L^2/s4``), ``^`` a power, ``|x|`` an absolute value, and
``max``/``min`` take comma-separated arguments. Precedence is Python's once
the products are written out, so ``beta c L^2/s4`` is ``beta*c*L**2/s4``
(evaluated left to right) and ``mu2/(2 e1)`` is ``mu2/(2*e1)``.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

_TOKEN = re.compile(
    r"\s*(?:(?P<num>\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)|(?P<name>[A-Za-z_]\w*)|(?P<op>[-+/*^(),|]))"
)
_FUNCTIONS = {"max": max, "min": min}


class Formula:
    """``Formula("beta T - beta c L^2/s4")``: ``str()`` is the text, calling it
    with a mapping of the symbols evaluates it (NumPy arrays broadcast)."""

    __slots__ = ("text", "lead", "_code")

    def __init__(self, text: str) -> None:
        self.text = text
        python, lead_end = _translate(text)
        self._code = compile(python, f"<formula {text!r}>", "eval")
        #: The first term of the top-level sum (the whole formula if it has one
        #: term): the positive term the other terms are paid from.
        self.lead = self if lead_end is None else Formula(text[:lead_end].rstrip())

    def __call__(self, symbols: Mapping[str, Any]) -> Any:
        return eval(self._code, {"__builtins__": {}, "abs": abs, **_FUNCTIONS}, dict(symbols))

    def __str__(self) -> str:
        return self.text

    def __repr__(self) -> str:
        return f"Formula({self.text!r})"


def _translate(text: str) -> tuple[str, int | None]:
    """Python source of ``text``, and where its first top-level term ends
    (None when it is a single term)."""
    out: list[str] = []
    pos, depth, bars = 0, 0, 0
    prev_ends_operand = False  # the previous token closes an operand
    lead_end: int | None = None
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:
            if text[pos:].strip() == "":
                break
            raise ValueError(f"formula {text!r}: cannot read {text[pos:]!r}")
        group = m.lastgroup
        if group is None:  # every match has one of the three groups
            raise ValueError(f"formula {text!r}: cannot read {text[pos:]!r}")
        start, pos = m.start(group), m.end()
        tok = m.group(group)
        # A bar closes the open |...| when an operand ends before it (|x| does
        # not nest here); otherwise it opens one.
        closing_bar = tok == "|" and bars > 0 and prev_ends_operand
        opens = group in ("num", "name") or tok == "(" or (tok == "|" and not closing_bar)
        if opens and prev_ends_operand:
            out.append("*")  # juxtaposition
        if group == "num":
            out.append(tok)
            prev_ends_operand = True
        elif group == "name":
            out.append(tok)
            prev_ends_operand = tok not in _FUNCTIONS
        elif tok in "(|" and opens:
            depth += 1
            bars += tok == "|"
            out.append("(" if tok == "(" else "abs(")
            prev_ends_operand = False
        elif tok in ")|":
            depth -= 1
            bars -= tok == "|"
            out.append(")")
            prev_ends_operand = True
        else:
            if tok in "+-" and depth == 0 and prev_ends_operand and lead_end is None:
                lead_end = start
            out.append("**" if tok == "^" else tok)
            prev_ends_operand = False
        if depth < 0 or bars < 0:
            raise ValueError(f"formula {text!r}: unbalanced brackets")
    if depth != 0 or bars != 0:
        raise ValueError(f"formula {text!r}: unbalanced brackets")
    return " ".join(out), lead_end
