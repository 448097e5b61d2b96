"""Generate the parameter reference and the default params files from the nodes' schemas.

``docs/parameters.md`` and ``<package>/config/<node>.yaml`` of sim_node, planner_node,
controller_node and recorder_node are written from :data:`SCHEMAS`, so the docs and the
defaults cannot drift from what the nodes declare; ``--check`` (run by the test suite) fails
when a file is stale.

Usage: ``python -m ur10_bringup.param_docs --write`` (or ``--check``) from the repository root.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

from ur10_analysis.recorder_params import RECORDER_PARAMETERS
from ur10_controller.parameters import CONTROLLER_PARAMETERS
from ur10_planner.config import PLANNER_PARAMETERS
from ur10_ros.params import ParameterSchema
from ur10_sim.config import SIM_PARAMETERS

SCHEMAS: tuple[ParameterSchema, ...] = (SIM_PARAMETERS, PLANNER_PARAMETERS,
                                        CONTROLLER_PARAMETERS, RECORDER_PARAMETERS)
"""The nodes' schemas: the loop's in the order of the data flow, then the recorder."""

HEADER = """# Node parameters

Generated from the nodes' parameter schemas (`python -m ur10_bringup.param_docs --write`);
do not edit by hand. Every node refuses to start (exit code 2, an error naming the parameter)
on an unknown name, a wrong type or a value outside what it accepts. Parameters marked live
can be changed while the node runs (`ros2 param set`), validated the same way; the others are
read once at start. Each node's defaults are also in `<package>/config/<node>.yaml`.
Floats are typed: write `1.0`, not `1`, in params files and on the command line.
"""


def expected_files(root: Path) -> dict[Path, str]:
    """Path -> generated content of every generated file under the repository ``root``."""
    files = {root / 'docs' / 'parameters.md':
             HEADER + ''.join('\n' + schema.markdown() for schema in SCHEMAS)}
    for schema in SCHEMAS:
        files[root / 'ur10_ws' / 'src' / schema.package / 'config' / f'{schema.node}.yaml'] = (
            schema.yaml())
    return files


def main(argv: list[str] | None = None) -> int:
    """Write (``--write``) or check (``--check``) the generated files; 1 when stale."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument('--write', action='store_true', help='write the files')
    mode.add_argument('--check', action='store_true', help='fail when a file is stale')
    parser.add_argument('--root', type=Path, default=Path.cwd(),
                        help='repository root (default: the current directory)')
    args = parser.parse_args(argv)
    stale = []
    for path, text in expected_files(args.root).items():
        current = path.read_text(encoding='utf-8') if path.exists() else None
        if current == text:
            continue
        if args.write:
            path.write_text(text, encoding='utf-8')
            print(f'wrote {path}')
        else:
            stale.append(str(path))
    if stale:
        print('stale (run python -m ur10_bringup.param_docs --write): ' + ', '.join(stale),
              file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
