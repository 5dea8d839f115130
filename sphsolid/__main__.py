"""``python -m sphsolid``: the command line (``cli.main``).

An interrupted command (exit 130) leaves through ``os._exit`` after the usual clean-up
(standard streams flushed, ``atexit`` handlers run): a stop that lands while a library
runs Python code from C can leave CPython's "unhandled KeyboardInterrupt" flag set even
though ``main`` caught the stop, and under ``python -m`` the interpreter then ends the
process by SIGINT (status -2) instead of exit 130, now and then when a signal comes
during start-up. The ``sphsolid`` console script exits by ``Py_Exit`` and is not
affected; every other exit status leaves the usual way.
"""
import atexit
import os
import sys

from .cli import main
from .errors import ExitCode

code = main()
if code == ExitCode.INTERRUPTED:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe or stream: nothing more to say
            pass
    atexit._run_exitfuncs()
    os._exit(int(code))
raise SystemExit(code)
