"""``python -m parc`` and the ``parc`` console script: stop signals are handled from the first instruction.

SIGTERM, SIGHUP and SIGINT get PARC's handler (:func:`parc.runtime.install_stop_handlers`) before the command
line and its heavy modules are imported, so a stop during start-up ends the process with 128 + n and no
traceback (it has opened no output yet), and a stop later closes every output (``end`` in the event log).
"""

import sys


def entry() -> int:
    """Install the stop handlers, then run :func:`parc.cli.main`; a stop before it started is 128 + n."""
    from parc.runtime import install_stop_handlers, stop_exit_code

    install_stop_handlers()
    try:
        from parc.cli import main

        return main()
    except KeyboardInterrupt as err:  # stopped while importing or reading the arguments: nothing was opened
        return stop_exit_code(err)


if __name__ == "__main__":
    sys.exit(entry())
