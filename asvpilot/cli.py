"""``asvpilot``: the MAVLink bridge service (the link, scheduler and state machine come with
the service issue; until then this entry point only documents itself)."""

from __future__ import annotations

import argparse
import sys


def _parser() -> argparse.ArgumentParser:
    return argparse.ArgumentParser(
        prog="asvpilot",
        description="MAVLink bridge running the Pan-Lai-Yang-Wu NN tracking controller. "
        "The live service is not built yet: use 'asvpilot-sim run' for offline scenarios.",
    )


def main(argv: list[str] | None = None) -> int:
    _parser().parse_args(argv)
    print(
        "asvpilot: the MAVLink service is not implemented yet; see 'asvpilot-sim run --help'",
        file=sys.stderr,
    )
    return 2


if __name__ == "__main__":
    sys.exit(main())
