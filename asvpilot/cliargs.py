"""The command-line parser every asvpilot command uses: a bad argument is one line, exit 2.

argparse's own ``error`` prints the whole usage block first; for a user that buries the one
line that says what is wrong, and a test cannot tell it from a crash."""

from __future__ import annotations

import argparse
import sys
from typing import NoReturn

__all__ = ["OneLineParser"]


class OneLineParser(argparse.ArgumentParser):
    """:class:`argparse.ArgumentParser` whose errors are one line on stderr, exit code 2.

    Subparsers made with ``add_subparsers`` are of the same class (argparse's default)."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message} (see {self.prog} --help)\n")
        sys.exit(2)
