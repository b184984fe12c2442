"""The parameter tables of the docs, written from the nodes' schemas.

    python -m forklift_nav.tools.param_docs        # rewrite the tables in docs/

A table sits between `<!-- parameters: NODE -->` and `<!-- end parameters -->` in a Markdown
file; everything between the two lines is replaced by `Schema.markdown_table()`. The tests
check that the committed docs equal what this writes.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
import re
import sys

from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.nav200.parameters import NAV200_DRIVER
from forklift_nav.params.schema import Schema
from forklift_nav.plc.parameters import PLC_BRIDGE
from forklift_nav.ros.visualizer_parameters import VISUALIZER
from forklift_nav.sim.parameters import PLANT_SIMULATOR

SCHEMAS: dict[str, Schema] = {s.node: s for s in (CONTROLLER, NAV200_DRIVER, PLC_BRIDGE,
                                                  PLANT_SIMULATOR, VISUALIZER)}
ROOT = Path(__file__).resolve().parents[2]
DOCS = ('docs/parameters.md', 'docs/nav200_driver.md', 'docs/plc_bridge.md')
_TABLE = re.compile(r'(<!-- parameters: (\w+) -->\n)(.*?)(<!-- end parameters -->)', re.S)


def with_tables(text: str) -> str:
    """`text` with every marked table rewritten from its node's schema."""
    def table(match: re.Match[str]) -> str:
        schema = SCHEMAS[match.group(2)]
        return f'{match.group(1)}{schema.markdown_table()}\n{match.group(4)}'
    return _TABLE.sub(table, text)


def main(argv: Sequence[str] | None = None) -> int:
    """Rewrite the tables of the docs in place; print the files that changed."""
    del argv
    for name in DOCS:
        path = ROOT / name
        text = path.read_text()
        new = with_tables(text)
        if new != text:
            path.write_text(new)
            print(f'rewrote the parameter tables of {name}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
