"""The parameter schemas: the one source of each node's parameters, checked without DDS."""
from pathlib import Path

import pytest
import yaml

from forklift_nav.core.controller_config import ControllerConfig
from forklift_nav.core.parameters import CONTROLLER
from forklift_nav.params.params_file import default_params_file
from forklift_nav.params.schema import Param, ParamError, Schema
from forklift_nav.tools import param_docs
from forklift_nav.tools.param_docs import SCHEMAS

SHIPPED = yaml.safe_load(default_params_file().read_text())


def test_a_value_is_checked_for_type_range_choices_and_finiteness():
    gain = Param('k', 0.5, 'a gain', '1/s', 0.0, 10.0)
    assert gain.check(2) == 2.0 and type(gain.check(2)) is float     # a file's 2 for 2.0
    for bad, why in ((11.0, 'outside'), ('x', 'must be a float'), (True, 'must be a float'),
                     (float('nan'), 'finite')):
        with pytest.raises(ParamError, match=why):
            gain.check(bad)
    law = Param('law', 'robust', 'the law', choices=('robust', 'nominal'))
    with pytest.raises(ParamError, match='one of robust, nominal'):
        law.check('fast')
    count = Param('n', 3, 'samples', '', 1, 100)
    with pytest.raises(ParamError, match='must be a int'):
        count.check(3.0)


def test_a_schema_refuses_a_bad_default_an_unknown_name_and_a_name_twice():
    with pytest.raises(ParamError):
        Param('k', -1.0, 'a gain', '', 0.0, 1.0)
    with pytest.raises(ParamError, match="has no parameter 'k_v9'"):
        CONTROLLER.check({'k_v9': 1.0})
    with pytest.raises(ValueError, match='twice'):
        Schema('n', [Param('a', 1, ''), Param('a', 2, '')])


@pytest.mark.parametrize('schema', SCHEMAS.values(), ids=list(SCHEMAS))
def test_the_shipped_params_file_matches_each_schema(schema: Schema):
    own = SHIPPED.get(f'/**/{schema.node}', {}).get('ros__parameters', {})
    flat = schema.resolve()                        # reads the shipped file
    assert flat == schema.defaults(), 'the shipped file and the schema disagree'
    undeclared = {k for k in _flatten(own) if k not in schema}
    assert undeclared == set(), f'{schema.node} does not declare these'


def test_every_shared_value_of_the_shipped_file_is_declared_by_some_node():
    shared = _flatten(SHIPPED['/**']['ros__parameters'])
    assert {k for k in shared if not any(k in s for s in SCHEMAS.values())} == set()


SAFETY = {
    'configuration_controller': ('truck.', 'limits.', 'workspace.', 'pose_timeout',
                                 'feedback_timeout', 'pose_check.'),
    'plc_bridge': ('truck.', 'limits.', 'send_rate', 'command_timeout', 'feedback_timeout'),
    'nav200_driver': ('truck.',),
}


@pytest.mark.parametrize('node', list(SAFETY))
def test_safety_parameters_are_read_only_with_physical_ranges(node: str):
    safety = [p for p in SCHEMAS[node] if p.name.startswith(SAFETY[node])]
    assert safety and all(p.read_only for p in safety), [p.name for p in safety]
    assert all(p.low is not None and p.high is not None for p in safety)
    # No value of 0 that would switch a limit or a timeout off.
    assert all(p.low > 0.0 for p in safety if not p.name.startswith('workspace.'))
    limits = {p.name: p.high for p in SCHEMAS[node] if p.name.startswith('limits.')}
    assert limits.get('limits.a_max', 0.0) <= 2.0 and limits.get('limits.v_max', 0.0) <= 3.0
    assert limits.get('limits.delta_rate_max', 0.0) <= 3.0


def test_a_partial_params_file_overrides_only_what_it_sets(tmp_path: Path):
    path = tmp_path / 'gains.yaml'
    path.write_text('/**:\n  ros__parameters:\n    k_v1: 0.3\n    limits: {v_max: 1.0}\n')
    values = CONTROLLER.resolve(path)
    assert values['k_v1'] == 0.3 and values['limits.v_max'] == 1.0
    assert {k: v for k, v in values.items() if k not in ('k_v1', 'limits.v_max')} == {
        k: v for k, v in CONTROLLER.defaults().items() if k not in ('k_v1', 'limits.v_max')}
    ControllerConfig.from_params(values)


def test_a_bad_value_in_a_params_file_is_refused_with_its_name(tmp_path: Path):
    path = tmp_path / 'bad.yaml'
    path.write_text('/**/configuration_controller:\n  ros__parameters:\n    k_v2: fast\n')
    with pytest.raises(ParamError, match='k_v2 must be a float'):
        CONTROLLER.resolve(path)


def test_the_docs_tables_are_written_from_the_schemas():
    stale = [name for name in param_docs.DOCS
             if (text := (param_docs.ROOT / name).read_text()) != param_docs.with_tables(text)]
    assert stale == [], 'run: .venv/bin/python -m forklift_nav.tools.param_docs'


def _flatten(tree: dict, prefix: str = '') -> dict:
    flat = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f'{prefix}{key}.'))
        else:
            flat[f'{prefix}{key}'] = value
    return flat
