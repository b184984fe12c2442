"""`python -m forklift_nav.nav200_emulator`: a NAV200 emulator on a pty, for bring-up.

The emulator itself is `forklift_nav.nav200.emulator.Nav200Emulator`; docs/nav200_driver.md
("Emulator") lists the options.
"""
from __future__ import annotations

import argparse
from collections.abc import Sequence
import signal
import sys
import threading

from forklift_nav.nav200.emulator import Nav200Emulator, SCAN_ANSWERS


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: serve a fixed pose until Ctrl-C (or SIGTERM)."""
    parser = argparse.ArgumentParser(prog='python -m forklift_nav.nav200_emulator',
                                     description='Emulate a SICK NAV200 on a pseudo-terminal.')
    parser.add_argument('--link', default='/tmp/nav200',
                        help='symlink to create for the port (default %(default)s)')
    parser.add_argument('--pose', nargs=3, type=float, default=(0.0, 0.0, 0.0),
                        metavar=('X', 'Y', 'THETA'), help="truck O_b pose in m, m, rad")
    parser.add_argument('--mount', nargs=3, type=float, default=(0.0, 0.0, 0.0),
                        metavar=('X', 'Y', 'YAW'),
                        help='scanner mounting offset from O_b in m, m, rad')
    parser.add_argument('--quality', type=int, default=95, help='quality byte (-2..100)')
    parser.add_argument('--reflectors', type=int, default=6, help='reflectors per fix')
    parser.add_argument('--scan-period', type=float, default=0.0,
                        help='one fix per scan-head revolution of this period (s, e.g. '
                             '0.125); 0 measures and answers at once')
    parser.add_argument('--scan-answer', choices=SCAN_ANSWERS, default='boundary',
                        help='with --scan-period: answer at the next boundary, or at once '
                             'with the last fix (default %(default)s)')
    parser.add_argument('--setup-delay', type=float, default=0.0,
                        help='seconds before a mode change (SA, PA, PN) or PL is answered')
    parser.add_argument('--strict', action='store_true',
                        help='refuse mode changes that skip standby')
    parser.add_argument('-v', '--verbose', action='store_true', help='print every telegram')
    args = parser.parse_args(argv)
    pose = tuple(args.pose)
    done = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: done.set())
    try:
        emulator = Nav200Emulator(lambda: pose, args.link, tuple(args.mount), args.quality,
                                  args.reflectors, strict=args.strict,
                                  scan_period=args.scan_period,
                                  scan_answer=args.scan_answer, setup_delay=args.setup_delay,
                                  log=print if args.verbose else None)
    except (OSError, ValueError) as exc:
        parser.error(str(exc))
    with emulator:
        print(f'NAV200 emulator on {emulator.path} (pty {emulator.pty_name}); '
              'Ctrl-C to stop', flush=True)
        done.wait()
    return 0



if __name__ == '__main__':
    sys.exit(main())
