"""The documented `python -m forklift_nav.replay`; the code is `tools.replay_cli`."""
import sys

from forklift_nav.tools.replay_cli import main

if __name__ == '__main__':
    sys.exit(main())
