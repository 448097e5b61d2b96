"""Run the fault-injection tests (ur10_bringup/test/test_faults.py) repeatedly, optionally with a
core kept busy, and count how the runs ended.

The CI machine is busier than a quiet development machine; this is how the fault tests were
checked against a loaded machine (the failures of one CI run were reproduced this way, see
RELIABILITY.md). Each run is a full pytest run of the module (about 75 s), in a temporary
folder of its own; the busy core is a spinning Python process, started here and ended here by
its PID (also on Ctrl-C). Prints one line per run and writes
``benchmarks/results/faults_under_load.json``.

    . scripts/env.sh && ur10_env
    python benchmarks/faults_under_load.py --runs 3 --busy
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import re
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
MODULE = ROOT / 'ur10_ws' / 'src' / 'ur10_bringup' / 'test' / 'test_faults.py'
RESULTS = ROOT / 'benchmarks' / 'results'
SUMMARY = re.compile(r'^=*\s*(\d+ (?:passed|failed|error)[^\n]*?) in [\d.]+s', re.M)


def main() -> int:
    """Run the module ``--runs`` times; exit 0 if every run passed."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--runs', type=int, default=3, help='pytest runs of test_faults.py')
    ap.add_argument('--busy', action='store_true', help='keep one core busy meanwhile')
    args = ap.parse_args()
    if args.runs < 1:
        ap.error('--runs must be >= 1')
    hog = (subprocess.Popen([sys.executable, '-c', 'while True: pass'])
           if args.busy else None)
    runs = []
    try:
        for k in range(1, args.runs + 1):
            with tempfile.TemporaryDirectory(prefix='faults_under_load_') as tmp:
                t0 = time.monotonic()
                proc = subprocess.run(
                    [sys.executable, '-m', 'pytest', str(MODULE), '-q', '-s', '-p',
                     'no:cacheprovider', f'--basetemp={tmp}/pytest'],
                    cwd=ROOT, capture_output=True, text=True)
                wall = time.monotonic() - t0
            out = proc.stdout + proc.stderr
            m = SUMMARY.search(out)
            failed = re.findall(r'^FAILED (\S+)', out, flags=re.M)
            runs.append({'run': k, 'exit_code': proc.returncode, 'wall_s': round(wall, 1),
                         'summary': m.group(1) if m else '?', 'failed': failed})
            print(f'run {k}/{args.runs}: exit {proc.returncode}, {wall:.0f} s, '
                  f'{m.group(1) if m else "no pytest summary"}'
                  + ''.join(f'\n    FAILED {f}' for f in failed), flush=True)
    finally:
        if hog is not None:
            hog.kill()
            hog.wait()
    passed = sum(r['exit_code'] == 0 for r in runs)
    print(f'{passed} of {len(runs)} runs passed ({"one core busy" if args.busy else "quiet"})')
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / 'faults_under_load.json').write_text(json.dumps(
        {'busy_core': args.busy, 'runs': runs, 'passed': passed}, indent=1))
    return 0 if passed == len(runs) else 1


if __name__ == '__main__':
    sys.exit(main())
