"""The user's choice of a number (seed Sec. 3.4: "the system only needs to receive the
corresponding number as input from the human user").

The seed's user strikes the number on a keyboard and notes that a keypad, a hand-held
device or speech recognition would do as well. Every source implements
:class:`ChoiceSource`; the rest of the system never knows which one answered.
"""

from __future__ import annotations

import select
import sys
from typing import Callable, Protocol, TextIO


class ChoiceSource(Protocol):
    def poll(self, shown: list[int], timeout_s: float) -> int | None | str:
        """Wait up to ``timeout_s`` for an answer: a shown number, ``None`` to quit, or
        ``"pending"`` when there is none yet."""
        ...


PENDING = "pending"


class FixedChoice:
    """An answer given beforehand (``--select N``)."""

    def __init__(self, number: int) -> None:
        self.number = number

    def poll(self, shown: list[int], timeout_s: float) -> int | None | str:
        from camproj.errors import InputError

        if self.number not in shown:
            raise InputError("--select", f"{self.number} is not shown (shown: {shown or 'none'})")
        return self.number


class TerminalChoice:
    """Asks on a terminal: a number that isn't shown, or anything that isn't a number,
    gets a short message and the question again; ``q`` or end of input quits."""

    def __init__(
        self, stdin: TextIO | None = None, stdout: TextIO | None = None,
        wait: Callable[[TextIO, float], bool] | None = None,
    ) -> None:  # fmt: skip
        self.stdin = stdin or sys.stdin
        self.stdout = stdout or sys.stdout
        self._wait = wait or _readable
        self._asked_for: list[int] | None = None

    def _ask(self, shown: list[int]) -> None:
        if shown != self._asked_for:
            listing = ", ".join(str(n) for n in shown) or "none"
            self.stdout.write(f"Which object should the robot grasp? [{listing}, q to quit] ")
            self.stdout.flush()
            self._asked_for = list(shown)

    def poll(self, shown: list[int], timeout_s: float) -> int | None | str:
        self._ask(shown)
        if not self._wait(self.stdin, timeout_s):
            return PENDING
        line = self.stdin.readline()
        if line == "":  # end of input
            self.stdout.write("\n")
            return None
        text = line.strip()
        self._asked_for = None
        if text.lower() in ("q", "quit", "exit"):
            return None
        if not text.isdigit():
            self.stdout.write(f"'{text}' is not a number.\n")
            return PENDING
        n = int(text)
        if n not in shown:
            self.stdout.write(f"{n} is not shown on the table.\n")
            return PENDING
        return n


def _readable(stream: TextIO, timeout_s: float) -> bool:
    try:
        r, _, _ = select.select([stream], [], [], max(0.0, timeout_s))
        return bool(r)
    except (ValueError, OSError, TypeError):  # not a selectable stream: block on it
        return True
