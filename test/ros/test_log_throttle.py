"""`LogThrottle`: one line per period, and the count of what it held back."""
from forklift_nav.ros.log_throttle import LogThrottle


def test_a_flood_gives_one_line_per_period_with_the_count_held_back() -> None:
    now = [0.0]
    throttle = LogThrottle(1.0, clock=lambda: now[0])
    lines = []
    for k in range(3000):                   # 1000 lines/s for 3 s
        now[0] = k * 1e-3
        line = throttle(f'goal {k}')
        if line is not None:
            lines.append(line)
    assert lines == ['goal 0', 'goal 1000 (and 999 more in the last 1 s)',
                     'goal 2000 (and 999 more in the last 1 s)']


def test_lines_further_apart_than_the_period_all_pass_unchanged() -> None:
    now = [0.0]
    throttle = LogThrottle(1.0, clock=lambda: now[0])
    for k in range(5):
        now[0] = 1.5 * k
        assert throttle(f'goal {k}') == f'goal {k}'
