"""The documented `python -m forklift_nav.plc_emulator`; the code is `plc.emulator`."""
import sys

from forklift_nav.plc.emulator import main

if __name__ == '__main__':
    sys.exit(main())
