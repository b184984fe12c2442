"""Params files that cannot be used: one `ParamsFileError` that names the file and why."""
from __future__ import annotations

from pathlib import Path

import pytest

from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.params.params_file import node_params, ParamsFileError, read_params_file


@pytest.mark.parametrize('text, why', [
    ('k_v2: [unclosed\n', 'not YAML at line 2'),
    ('- a\n- b\n', "expected node sections such as '/**:', not a list"),
    ('/**: 3\n', "section '/**' must be a mapping, not a int"),
    ('/**:\n  ros__parameters: [1, 2]\n', '/**: ros__parameters must be a mapping'),
    ('fleet:\n  truck1: text\n', "section 'fleet/truck1' must be a mapping"),
])
def test_a_broken_file_is_one_error_naming_the_file(tmp_path: Path, text: str, why: str):
    path = tmp_path / 'broken.yaml'
    path.write_text(text)
    with pytest.raises(ParamsFileError) as caught:
        node_params('configuration_controller', path)
    message = str(caught.value)
    assert message.startswith(f'params file {path}: ') and why in message
    assert '\n' not in message


def test_a_missing_or_unreadable_file_is_named(tmp_path: Path):
    with pytest.raises(ParamsFileError, match=r'missing\.yaml: no such file'):
        read_params_file(tmp_path / 'missing.yaml')
    with pytest.raises(ParamsFileError, match='cannot read it: Is a directory'):
        read_params_file(tmp_path)


def test_an_empty_file_sets_nothing(tmp_path: Path):
    path = tmp_path / 'empty.yaml'
    path.write_text('# nothing\n')
    assert CONTROLLER.resolve(path) == CONTROLLER.defaults()
