"""Every package's package.xml declares what its code and its tests import.

rosdep and colcon read dependencies from package.xml only: a module imported by a package's
code must be an exec (or plain) dependency, one imported only by its tests a test dependency.
Imports are read with ``ast`` (top-level and inside functions); the standard library, the
package itself and the test folder's own helper modules need no declaration. Modules without a
rosdep key (rosbags, mcap) are pip requirements instead: they must be in requirements.txt and
named in a package.xml comment.
"""

from __future__ import annotations

import ast
from pathlib import Path
import re
import sys
import xml.etree.ElementTree as ET

import pytest

SRC = Path(__file__).resolve().parents[2]
REPO = SRC.parents[1]
# The Python packages (ament_python); the interface package ur10_msgs has no Python code.
PACKAGES = sorted(p.parent.name for p in SRC.glob('*/package.xml')
                  if '<build_type>ament_python</build_type>' in p.read_text())

# Imported module -> rosdep key, where the two differ.
ROSDEP_KEY = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
              'pytest': 'python3-pytest', 'matplotlib': 'python3-matplotlib'}
# Imported module -> pip requirement, for modules rosdep has no key for.
PIP_ONLY = {'rosbags': 'rosbags', 'mcap': 'mcap', 'mcap_ros2': 'mcap-ros2-support',
            'lz4': 'lz4', 'backports': 'backports.zstd'}
# Standard library modules of newer Pythons than this one (tried first where available).
NEWER_STDLIB = {'compression'}


def imported_modules(files: list[Path]) -> set[str]:
    """Top-level names of the absolute imports in ``files``."""
    names: set[str] = set()
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names.update(alias.name.split('.')[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split('.')[0])
    return names


def declared(package: str) -> tuple[set[str], set[str]]:
    """(run-time keys, test keys) of a package.xml: depend / exec_depend, test_depend."""
    root = ET.parse(SRC / package / 'package.xml').getroot()
    run = {e.text.strip() for tag in ('depend', 'exec_depend') for e in root.iter(tag)
           if e.text}
    test = {e.text.strip() for e in root.iter('test_depend') if e.text}
    return run, test


def undeclared(package: str, modules: set[str], keys: set[str], local: set[str]) -> list[str]:
    """The modules among ``modules`` that need a key that is not in ``keys``."""
    missing = []
    stdlib = set(sys.stdlib_module_names) | NEWER_STDLIB
    for name in sorted(modules - stdlib - local - {package}):
        if name in PIP_ONLY:
            continue  # checked by test_pip_only_modules_are_requirements
        if ROSDEP_KEY.get(name, name) not in keys:
            missing.append(f'{name} (key {ROSDEP_KEY.get(name, name)})')
    return missing


@pytest.mark.parametrize('package', PACKAGES)
def test_code_imports_are_exec_dependencies(package: str) -> None:
    run, _ = declared(package)
    code = sorted((SRC / package / package).rglob('*.py'))
    assert code, f'{package}: no modules found'
    missing = undeclared(package, imported_modules(code), run, set())
    assert not missing, f'{package}/package.xml lacks exec_depend for {missing}'


@pytest.mark.parametrize('package', PACKAGES)
def test_test_imports_are_declared(package: str) -> None:
    run, test = declared(package)
    tests = sorted((SRC / package / 'test').glob('*.py'))
    local = {p.stem for p in tests}
    missing = undeclared(package, imported_modules(tests), run | test, local)
    assert not missing, f'{package}/package.xml lacks test_depend for {missing}'


def test_pip_only_modules_are_requirements() -> None:
    requirements = {re.split(r'[=<>\[ ;]', line.strip())[0].lower()
                    for line in (REPO / 'requirements.txt').read_text().splitlines()
                    if line.strip() and not line.startswith('#')}
    for package in PACKAGES:
        files = sorted((SRC / package).rglob('*.py'))
        used = imported_modules(files) & set(PIP_ONLY)
        xml_text = (SRC / package / 'package.xml').read_text()
        for name in sorted(used):
            assert PIP_ONLY[name] in requirements, f'{PIP_ONLY[name]} not in requirements.txt'
            assert PIP_ONLY[name].split('-')[0] in xml_text, (
                f'{package}/package.xml does not name the pip requirement {PIP_ONLY[name]}')


def test_a_missing_dependency_is_found(tmp_path: Path) -> None:
    """The check itself: an import of an undeclared module is reported."""
    module = tmp_path / 'm.py'
    module.write_text('import os\nimport yaml\nfrom geometry_msgs.msg import Pose\n'
                      'from . import sibling\n')
    names = imported_modules([module])
    assert names == {'os', 'yaml', 'geometry_msgs'}
    assert undeclared('x', names, {'geometry_msgs'}, set()) == ['yaml (key python3-yaml)']
    assert undeclared('x', names, {'geometry_msgs', 'python3-yaml'}, set()) == []
