"""The documented `python -m forklift_nav.scenario`; the code is `tools.scenario_cli`."""
import sys

from forklift_nav.tools.scenario_cli import main

if __name__ == '__main__':
    sys.exit(main())
