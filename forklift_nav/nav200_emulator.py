"""The documented `python -m forklift_nav.nav200_emulator`; the code is `nav200.emulator`."""
import sys

from forklift_nav.nav200.emulator import main

if __name__ == '__main__':
    sys.exit(main())
