"""absl's app.run for the command-line front-ends, with errors a person can read.

A bad flag value or a usage error prints one line, `PROGRAM: error: PROBLEM (see
--help)`, on stderr and exits with status 2: no traceback, no page of help. Ctrl-C
(or a KeyboardInterrupt a script raises on SIGTERM) that the script does not handle
itself prints `PROGRAM: interrupted` and exits with status 130.
"""

import os
import sys

from absl import app, flags


def _program() -> str:
    return os.path.basename(sys.argv[0]) if sys.argv else "synergy_suite"


def _fail(message: str):
    first = " ".join(str(message).split())  # one line, whatever the message held
    print(f"{_program()}: error: {first} (see --help)", file=sys.stderr)
    sys.exit(2)


def _parse_flags(argv):
    try:
        return flags.FLAGS(argv)
    except flags.Error as e:
        _fail(e)


def run(main):
    """Runs `main` as app.run does; flag errors and app.UsageError become one line."""
    def guarded(argv):
        try:
            return main(argv)
        except app.UsageError as e:
            _fail(e)
        except KeyboardInterrupt:
            print(f"{_program()}: interrupted", file=sys.stderr)
            sys.exit(130)

    app.run(guarded, flags_parser=_parse_flags)
