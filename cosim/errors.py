"""The errors of the project, in one light module that every layer may import.

Each says what was wrong and where in its message. ScenarioError, BuildError and
OutDirError are bad input (the command line's exit status 2); FmuError is an FMU that
refused a call or misbehaved: bad input at set-up (exit 2), a failed run while stepping
(exit 1, the results kept).
"""
from __future__ import annotations

from typing import Optional, Sequence

__all__ = ["ScenarioError", "FmuError", "BuildError", "OutDirError", "StudyError", "INPUT_ERRORS",
           "STATUS_LABELS", "Terminated"]

STATUS_LABELS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")


class ScenarioError(ValueError):
    """A scenario that cannot run; the message names the file and the key or variable."""


class BuildError(RuntimeError):
    """An FMU could not be built; the message names the FMU and the cause."""


class OutDirError(ValueError):
    """The results folder cannot be used: the message names it and why."""


class StudyError(ValueError):
    """A study that cannot run; the message names the file and the key."""


class Terminated(KeyboardInterrupt):
    """SIGTERM (a CI runner, systemd or a batch scheduler stopping the process), raised
    like Ctrl-C's KeyboardInterrupt so that the same clean-up runs; the command line
    exits 143 (128 + SIGTERM) on it, 130 on KeyboardInterrupt itself."""


def _label(status: int) -> str:
    return STATUS_LABELS[status] if 0 <= status < len(STATUS_LABELS) else f"status {status}"


class FmuError(RuntimeError):
    """An FMI call returned Discard, Error or Fatal (or the FMU misbehaved otherwise).

    ``instance``: the instance name; ``function``: the FMI function; ``status``: the FMI
    status (None when the master itself detected the fault, e.g. a non-finite output);
    ``messages``: the FMU's own log lines; ``time``: the communication point, if stepping.
    """

    def __init__(self, instance: str, function: str, status: Optional[int],
                 messages: Sequence[str] = (), time: Optional[float] = None,
                 detail: Optional[str] = None):
        self.instance = instance
        self.function = function
        self.status = status
        self.messages = list(messages)
        self.time = time
        where = f" at t = {time:.6g} s" if time is not None else ""
        head = f"{instance}: {function} returned {_label(status)}{where}" if status is not None \
            else f"{instance}: {function}{where}"
        text = detail or "; ".join(self.messages) or "the FMU logged no message"
        super().__init__(f"{head}: {text}")


#: bad input, reported in one line with no traceback
INPUT_ERRORS = (ScenarioError, FmuError, BuildError, OutDirError)
