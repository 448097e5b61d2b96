"""The parameter reference and the default params files are what the schemas generate.

docs/parameters.md and each node's config/<node>.yaml come from the nodes' parameter schemas
(ur10_bringup.param_docs); a hand edit, or a schema change without regenerating, fails here.
The schemas themselves are checked against the running nodes in test_ros_native.py.
"""

from __future__ import annotations

from pathlib import Path
import shutil

import pytest
import yaml

from ur10_bringup.param_docs import expected_files, main, SCHEMAS
from ur10_ros.params import Param, ParameterError, ParameterSchema

REPO = Path(__file__).resolve().parents[4]


def test_generated_files_are_fresh() -> None:
    assert main(['--check', '--root', str(REPO)]) == 0, (
        'run: python -m ur10_bringup.param_docs --write')


def test_check_fails_on_a_stale_file_and_write_repairs_it(tmp_path: Path) -> None:
    for path in expected_files(REPO):
        target = tmp_path / path.relative_to(REPO)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(path, target)
    doc = tmp_path / 'docs' / 'parameters.md'
    doc.write_text(doc.read_text().replace('| `rate_hz` |', '| `rate` |', 1))
    assert main(['--check', '--root', str(tmp_path)]) == 1
    assert main(['--write', '--root', str(tmp_path)]) == 0
    assert main(['--check', '--root', str(tmp_path)]) == 0


@pytest.mark.parametrize('schema', SCHEMAS, ids=[s.node for s in SCHEMAS])
def test_params_file_parses_to_the_defaults(schema: ParameterSchema) -> None:
    text = expected_files(REPO)[REPO / 'ur10_ws' / 'src' / schema.package / 'config'
                                / f'{schema.node}.yaml']
    values = yaml.safe_load(text)[schema.node]['ros__parameters']
    assert schema.parse(values) == schema.defaults()
    # Every parameter is in the file, set or (an unset array) commented out.
    for name in schema.names:
        assert f'    {name}: ' in text or f'    # {name}: ' in text, name


@pytest.mark.parametrize('schema', SCHEMAS, ids=[s.node for s in SCHEMAS])
def test_every_parameter_has_a_description_and_the_docs_show_it(
        schema: ParameterSchema) -> None:
    docs = expected_files(REPO)[REPO / 'docs' / 'parameters.md']
    for p in schema.params:
        assert p.description.strip(), p.name
        assert f'| `{p.name}` |' in docs and p.description in docs, p.name


def test_schema_parse_refuses_what_the_node_refuses() -> None:
    schema = ParameterSchema('n', 'pkg', [
        Param('rate_hz', 500.0, 'Hz', 'rate', low=1.0, high=5000.0),
        Param('mode', 'a', '', 'mode', choices=('a', 'b')),
        Param('q', (), 'rad', 'joints', kind='float[]', lengths=(0, 6)),
        Param('gain', 1.0, '1/s', 'gain', kind='float|float[]', lengths=(1, 3)),
        Param('n', 2, '', 'count', low=0, high=10),
        Param('on', False, '', 'switch'),
    ])
    assert schema.parse({'rate_hz': 100, 'gain': [1, 2, 3], 'use_sim_time': True}) == {
        'rate_hz': 100.0, 'mode': 'a', 'q': (), 'gain': (1.0, 2.0, 3.0), 'n': 2, 'on': False}
    for values, message in (
            ({'rate': 1.0}, "unknown parameter(s) 'rate' (did you mean 'rate_hz'?)"),
            ({'rate_hz': 0.5}, "'rate_hz' must be values in [1, 5000], got 0.5"),
            ({'rate_hz': float('nan')}, "'rate_hz' must be values in [1, 5000]"),
            ({'rate_hz': 'fast'}, "'rate_hz' must be a number in [1, 5000], got 'fast'"),
            ({'mode': 'c'}, "'mode' must be one of ['a', 'b'], got 'c'"),
            ({'q': [0.0] * 5}, "'q' must be 0 or 6 values"),
            ({'gain': [1.0, 2.0]}, "'gain' must be 1 or 3 values"),
            ({'n': 2.0}, "'n' must be an integer in [0, 10], got 2.0"),
            ({'n': True}, "'n' must be an integer"),
            ({'on': 1}, "'on' must be true or false, got 1")):
        with pytest.raises(ParameterError, match=None) as err:
            schema.parse(values)
        assert message in str(err.value), (values, str(err.value))
