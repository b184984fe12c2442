"""What the package's command lines share."""
from __future__ import annotations

import argparse
from collections.abc import Callable
import math
import sys

ROSBAGS_INSTALL = "pip install 'rosbags>=0.11,<0.12'"


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line and exit code 2, without the usage text."""

    def error(self, message: str) -> None:
        """Exit with code 2 and one line naming the problem."""
        self.exit(2, f'{self.prog}: error: {message}\n')


def finite(text: str) -> float:
    """An argparse type: a finite number, else one line naming the text."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text}') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'not a finite number: {text}')
    return value


def positive(text: str) -> float:
    """An argparse type: a finite number > 0."""
    value = finite(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f'must be > 0: {text}')
    return value


def not_negative(text: str) -> float:
    """An argparse type: a finite number >= 0."""
    value = finite(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f'must be >= 0: {text}')
    return value


def count(text: str) -> int:
    """An argparse type: a whole number >= 0 (a seed, a number of runs)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not an integer: {text}') from None
    if value < 0:
        raise argparse.ArgumentTypeError(f'must be >= 0: {text}')
    return value


def whole_number(low: int, high: int, what: str) -> Callable[[str], int]:
    """An argparse type: a whole number of `what` from `low` to `high`."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = low - 1
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f'{text!r} is not a number of {what} '
                                             f'({low}..{high})')
        return value
    return parse


def require_rosbags(prog: str) -> None:
    """Exit with code 2 and one line if rosbags, which only the bag tools need, is missing.

    The nodes run without it; on the truck it comes from pip (docs/truck.md).
    """
    try:
        import rosbags  # noqa: F401
    except ImportError:
        print(f'{prog}: error: the bag tools need the rosbags package, which is not '
              f'installed: {ROSBAGS_INSTALL}', file=sys.stderr)
        raise SystemExit(2) from None
