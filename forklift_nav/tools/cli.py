"""What the package's command lines share."""
from __future__ import annotations

import argparse


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line and exit code 2, without the usage text."""

    def error(self, message: str) -> None:
        """Exit with code 2 and one line naming the problem."""
        self.exit(2, f'{self.prog}: error: {message}\n')
