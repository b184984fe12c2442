"""The README is a newcomer's guide: short, readable lines, and every link it gives exists."""
from __future__ import annotations

from pathlib import Path
import re

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / 'README.md'
MAX_LINES = 250
MAX_WIDTH = 120          # outside code blocks


def prose_lines(text: str) -> list[tuple[int, str]]:
    """(line number, line) of the lines outside ``` code blocks."""
    found, code = [], False
    for number, line in enumerate(text.splitlines(), 1):
        if line.startswith('```'):
            code = not code
        elif not code:
            found.append((number, line))
    return found


def test_the_readme_is_short_and_its_lines_are_readable() -> None:
    text = README.read_text()
    assert len(text.splitlines()) <= MAX_LINES
    wide = [number for number, line in prose_lines(text) if len(line) > MAX_WIDTH]
    assert wide == [], f'README lines over {MAX_WIDTH} characters: {wide}'


def test_every_link_of_the_readme_and_the_docs_exists() -> None:
    for page in [README, *sorted((ROOT / 'docs').glob('*.md'))]:
        for target in re.findall(r'\]\(([^)#\s]+)(?:#[^)]*)?\)', page.read_text()):
            if not target.startswith(('http://', 'https://')):
                assert (page.parent / target).exists(), f'{page.name} links to {target}'
