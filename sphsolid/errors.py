"""Exit codes of the command line, and the exceptions that end a command with one.

A command that cannot go on raises a :class:`CommandError` (or a subclass) whose
message is one line for the user; ``cli.main`` prints it as ``sphsolid: error: MESSAGE``
on stderr and exits with the exception's :attr:`~CommandError.code`. The README's table
of exit codes lists the same codes.
"""
from __future__ import annotations

from enum import IntEnum


class ExitCode(IntEnum):
    """The exit status of ``sphsolid``."""

    OK = 0
    #: an unknown command or option, or an option value that cannot mean anything
    USAGE = 2
    #: an invalid scene (bad key, value, mesh or geometry), or for ``mesh``/``render`` an
    #: OUT that is not a usable run; nothing was run
    SCENE = 3
    #: the simulation went unstable; finished frames stay readable
    UNSTABLE = 4
    #: an output folder problem (it holds another run, or cannot be written)
    OUTPUT = 5
    #: ``run --resume`` cannot resume (no, a corrupt or another scene's checkpoint)
    RESUME = 6
    #: an external tool is missing or failed (``render``: POV-Ray, ffmpeg for --video)
    TOOL = 7
    #: interrupted (Ctrl-C or SIGTERM); finished frames stay readable
    INTERRUPTED = 130


class CommandError(Exception):
    """An expected failure of a command: one line for the user, and the exit code."""

    code = ExitCode.USAGE

    def __init__(self, message: str, code: ExitCode | None = None):
        super().__init__(message)
        if code is not None:
            self.code = ExitCode(code)


class UsageError(CommandError):
    """An option value that cannot mean anything (argparse checks the rest)."""

    code = ExitCode.USAGE


class InputError(CommandError):
    """A scene, or a folder that is not a usable run output (``mesh``, ``render``)."""

    code = ExitCode.SCENE


class RunUnstable(CommandError):
    """The run went unstable; the message names the time, step, quantity and particles."""

    code = ExitCode.UNSTABLE


class OutputError(CommandError):
    """The output folder holds something a run must not replace, or cannot be written."""

    code = ExitCode.OUTPUT


class ResumeError(CommandError):
    """A run cannot be resumed (``run --resume``)."""

    code = ExitCode.RESUME


class ToolError(CommandError):
    """An external tool (POV-Ray, ffmpeg) is missing or failed."""

    code = ExitCode.TOOL


class Interrupted(CommandError):
    """Ctrl-C or SIGTERM, with what the command keeps (its finished frames)."""

    code = ExitCode.INTERRUPTED
