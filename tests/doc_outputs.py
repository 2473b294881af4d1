"""Reading the docs' shown outputs: ``print(...)  # output — prose`` comments, compared with what prints.

Used by tests/test_docs.py: :func:`shown_outputs` finds the comments of a code block, and
:func:`same_output` compares one with the printed text, numbers as rounded in the comment.
"""

from __future__ import annotations

import io
import math
import re
import tokenize

__all__ = ["PROSE", "RTOL", "same_output", "shown_outputs"]

#: Separates a shown output from the prose that follows it in a ``print(...)  # output — prose`` comment.
PROSE = " — "
#: A number as printed by Python or numpy (``3.``, ``1e-05``, ``-0.595``, ``nan``).
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?|nan|inf)")
#: Relative difference allowed beyond the comment's rounding: the runs are the same bit for bit on one machine
#: (developer notes, rule 12); another BLAS or CPU changes the last bits, which a closed loop of a few thousand
#: samples can grow to about 1e-9, far below the 3–4 digits a comment shows.
RTOL = 1e-6


def shown_outputs(code: str) -> dict[int, str]:
    """``{line: shown output}`` for each one-line ``print(...)`` of ``code`` with a trailing comment."""
    shown = {}
    for token in tokenize.generate_tokens(io.StringIO(code).readline):
        if token.type != tokenize.COMMENT:
            continue
        line = token.line.lstrip()
        if line.startswith("print(") and token.start[1] > 0:
            shown[token.start[0]] = token.string[1:].strip().split(PROSE)[0].strip()
    return shown


def _tokens(text: str) -> list[str]:
    text = re.sub(r"\s+", " ", text.strip())
    text = re.sub(r"([\[(]) ", r"\1", text)  # numpy pads "[ 1.  2.]"; the comment need not
    text = re.sub(r" ([\])])", r"\1", text)
    return [part for part in re.split(f"({_NUMBER.pattern}|\\.\\.\\.| )", text) if part]


def _half_unit(number: str) -> float:
    """Half a unit in the last decimal shown: ``14.80`` → 0.005, ``1.2e-05`` → 5e-07.

    A number without decimals (``6``, ``15.``, ``1.e-05``) is exact: numpy prints ``15.`` only for 15.0.
    """
    mantissa, _, exponent = number.lower().partition("e")
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    return 0.5 * 10.0 ** (int(exponent or 0) - decimals) if decimals else 0.0


def same_output(shown: str, printed: str) -> bool:
    """Whether ``printed`` is what the comment ``shown`` says: text equal, numbers as rounded in ``shown``.

    A number of the comment stands for the printed number rounded to the digits it shows (``14.80``
    for 14.7982), within :data:`RTOL` more; ``...`` stands for any run of tokens.
    """
    want, got = _tokens(shown), _tokens(printed)

    def match(i: int, j: int) -> bool:
        if i == len(want):
            return j == len(got)
        if want[i] == "...":
            return any(match(i + 1, k) for k in range(j, len(got) + 1))
        if j == len(got):
            return False
        a, b = want[i], got[j]
        if _NUMBER.fullmatch(a) and _NUMBER.fullmatch(b):
            x, y = float(a), float(b)
            if math.isnan(x) or math.isnan(y):
                return math.isnan(x) and math.isnan(y) and match(i + 1, j + 1)
            close = x == y or abs(x - y) <= _half_unit(a) * (1 + 1e-9) + RTOL * abs(x)
            return close and match(i + 1, j + 1)
        return a == b and match(i + 1, j + 1)

    return match(0, 0)
