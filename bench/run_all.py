"""Run every bench/bench_*.py; print their JSON as one JSON object (keyed by script name).

Each script runs with the checkout's .venv python (else this interpreter).

Progress goes to stderr; a benchmark that fails or prints no JSON is reported with its
return code and the tail of its stderr instead of its result. Exit code 1 if any failed.
"""
import glob
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
TIMEOUT_S = 1800
VENV_PYTHON = os.path.join(os.path.dirname(HERE), '.venv', 'bin', 'python')
PYTHON = VENV_PYTHON if os.path.exists(VENV_PYTHON) else sys.executable
ON_REQUEST = {'bench_soak.py',         # about 20 minutes: not part of a plain run
              'bench_replay_memory.py'}   # a 1 GB bag, 3 minutes and more


def run(path):
    start = time.perf_counter()
    try:
        proc = subprocess.run([PYTHON, path], capture_output=True, text=True,
                              timeout=TIMEOUT_S, cwd=os.path.dirname(HERE))
    except subprocess.TimeoutExpired:
        return {'error': f'timed out after {TIMEOUT_S} s'}, False
    elapsed = time.perf_counter() - start
    if proc.returncode != 0:
        return {'error': f'exit code {proc.returncode}', 'stderr': proc.stderr[-2000:],
                'wall_s': round(elapsed, 2)}, False
    try:
        result = json.loads(proc.stdout)
    except json.JSONDecodeError as exc:
        return {'error': f'no JSON on stdout: {exc}', 'stdout': proc.stdout[-2000:]}, False
    if isinstance(result, dict):
        result.setdefault('wall_s', round(elapsed, 2))
    return result, True


def main(argv):
    names = sorted(glob.glob(os.path.join(HERE, 'bench_*.py')))
    if argv:
        names = [n for n in names if any(a in os.path.basename(n) for a in argv)]
    else:   # the long ones run when named (./run.sh bench soak)
        names = [n for n in names if os.path.basename(n) not in ON_REQUEST]
    results = {}
    ok = True
    for n, path in enumerate(names, 1):
        name = os.path.splitext(os.path.basename(path))[0]
        print(f'run_all: [{n}/{len(names)}] {name} ...', file=sys.stderr, flush=True)
        results[name], good = run(path)
        ok = ok and good
        print(f'run_all: [{n}/{len(names)}] {name} {"done" if good else "FAILED"}',
              file=sys.stderr, flush=True)
    print(json.dumps(results, indent=2))
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
