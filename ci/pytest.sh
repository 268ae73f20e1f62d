#!/usr/bin/env bash
# Run the test suite with the given python (default: .venv/bin/python), spread over the machine's cores
# (pytest-xdist; PYTEST_WORKERS=N sets the number of worker processes, 0 runs in this process).
# About half of the suite's wall time is waiting (Ray start-up, subprocess sweeps), so two workers on a
# 2-core box roughly halve it (measured: bench/RESULTS.md, "test suite wall time").
# pytest exits 5 when it collected no tests; that must fail loudly, not pass as "nothing broke".
set -uo pipefail
py=${1:-.venv/bin/python}
shift || true
workers=${PYTEST_WORKERS:-auto}
if ! [[ "$workers" =~ ^([0-9]+|auto)$ ]]; then
    echo "ci/pytest.sh: PYTEST_WORKERS=$workers: give a number of worker processes (0: none) or auto" >&2
    exit 2
fi
dist=()
if [ "$workers" != 0 ]; then
    # worksteal: an idle worker takes queued tests from a busy one (the suite's tests range from ms to ~1 min).
    dist=(-n "$workers" --maxprocesses 4 --dist worksteal)
fi
"$py" -m pytest "${dist[@]}" "$@"
rc=$?
if [ "$rc" -eq 5 ]; then
    echo "ci/pytest.sh: pytest collected no tests (exit 5) -- failing" >&2
    exit 1
fi
exit "$rc"
