"""The paper-style figure: one row per setup, the snapshot marked, what is clipped said."""
from matplotlib.lines import Line2D
import pytest

from forklift_nav.sim.scenario import PAPERS_LAWS, run_scenario
from forklift_nav.tools.plots import COLUMNS, paper_figure, save

SNAPSHOT = 8.0
PAPER = 'robust (0.013, -0.010, 0.000)'
V_COLUMN, DELTA_COLUMN = 5, 6          # the columns of v_d and delta_d


@pytest.fixture(scope='module')
def runs() -> list:
    """Figs. 6-9 for 10 s: the paper's laws on its unlimited truck, then ours on the real one."""
    gains = {'law': 'robust', 'k_v1': 0.5, 'epsilon': 0.005, 'duration': 10.0, 'record': True}
    return [("paper's laws, robust", run_scenario((3, 3, 0), (0, 0, 0), **gains, **PAPERS_LAWS)),
            ('ours, real truck, robust', run_scenario((3, 3, 0), (0, 0, 0), **gains))]


def texts(ax) -> list[str]:
    """Every text drawn inside an axes."""
    return [t.get_text() for t in ax.texts]


def test_one_row_per_setup_with_the_pose_at_the_snapshot_beside_the_papers(runs, tmp_path):
    fig = paper_figure(runs, snapshot=SNAPSHOT, paper=PAPER, title='Figs. 6-9')
    assert len(fig.axes) == len(runs) * len(COLUMNS)
    for row, (label, result) in enumerate(runs):
        head = fig.axes[row * len(COLUMNS)]
        x, y, theta = result.pose_at(SNAPSHOT)
        header = ' '.join(' '.join(texts(head)).split())    # as one line, unwrapped
        assert label in header
        assert f'at 8 s: ({x:.3f}, {y:.3f}, {theta:.3f})' in header
        assert f'paper: {PAPER}' in header
        for ax in fig.axes[row * len(COLUMNS) + 3:(row + 1) * len(COLUMNS)]:
            marks = [line for line in ax.get_lines()
                     if isinstance(line, Line2D) and list(line.get_xdata()) == [SNAPSHOT] * 2]
            assert marks, f'no snapshot line in {ax.get_title()!r} of row {row}'
    path = tmp_path / 'fig.png'
    save(fig, path)
    data = path.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n'
    assert len(data) < 600_000


def test_a_chattering_command_is_clipped_to_the_trucks_range_and_says_so(runs):
    fig = paper_figure(runs, snapshot=SNAPSHOT, paper=PAPER)
    papers_v = fig.axes[V_COLUMN]
    peak = max(abs(v) for v in runs[0][1].trace.v_d)
    assert peak > 5.0                       # the paper's truck takes any speed
    assert papers_v.get_ylim()[1] < 2.5     # shown within the truck's range anyway
    assert [t for t in texts(papers_v) if t == f'clipped: |v_d| {peak:.3g} m/s']
    ours = fig.axes[len(COLUMNS):]
    assert not [t for ax in ours for t in texts(ax) if t.startswith('clipped')]
    assert not [t for t in texts(fig.axes[DELTA_COLUMN]) if t.startswith('clipped')]


def test_an_unrecorded_run_is_refused(runs):
    result = run_scenario((1, 0, 0), (0, 0, 0), duration=1.0)
    with pytest.raises(ValueError, match='record=True'):
        paper_figure([('no trace', result)], snapshot=SNAPSHOT, paper=PAPER)

