"""Run the CLI in-process and check the contract every run must keep.

A run ends with exit 0 and a valid result (strict JSON where ``--json`` was asked), or exit 2
and one line ``error: ...`` on stderr (exit 1 only where a row allows it: a diverged run or a
failed study); never an internal error, a traceback or a hang past its limit.
"""

from __future__ import annotations

import contextlib
import io
import json
import signal
from dataclasses import dataclass

from receptance.cli import main


class Hang(Exception):
    """A run went past its time limit."""


@dataclass
class Outcome:
    code: int
    out: str
    err: str


def run_cli(argv: list[str], limit: float = 30.0) -> Outcome:
    """``receptance ARGV`` in this process: exit status, stdout, stderr."""
    out, err = io.StringIO(), io.StringIO()

    def alarm(signum, frame):
        raise Hang(f"receptance {' '.join(argv)} ran past {limit} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, limit)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                main(list(argv))
                code = 0
            except SystemExit as exc:
                code = 0 if exc.code is None else exc.code
                if not isinstance(code, int):
                    err.write(f"{code}\n")
                    code = 1
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    return Outcome(code, out.getvalue(), err.getvalue())


def _strict(text: str):
    def bad(token):
        raise ValueError(f"non-strict JSON token {token}")

    return json.loads(text, parse_constant=bad)


def contract_violation(argv: list[str], o: Outcome, allow: tuple[int, ...] = (0, 2)) -> str | None:
    """What is wrong with an outcome, or None when it keeps the contract."""
    if "Traceback" in o.err or "internal error" in o.err:
        return f"internal error: {o.err.strip()[-400:]}"
    if o.code not in allow:
        return f"exit {o.code} (allowed {allow}): {o.err.strip()[-400:]}"
    if o.code == 2:
        lines = o.err.strip().splitlines()
        if len(lines) != 1 or not lines[0].startswith("error: "):
            return f"exit 2 without one 'error: ' line on stderr: {o.err!r}"[:600]
        if len(lines[0]) > 2000:
            return "error line longer than 2000 characters"
    if o.code == 0 and "--json" in argv:
        try:
            _strict(o.out)
        except ValueError as exc:
            return f"--json output is not strict JSON ({exc}): {o.out[:300]!r}"
    return None
