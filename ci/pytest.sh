#!/usr/bin/env bash
# Run the test suite with the given python (default: .venv/bin/python).
# pytest exits 5 when it collected no tests; that must fail loudly, not pass as "nothing broke".
set -uo pipefail
py=${1:-.venv/bin/python}
shift || true
"$py" -m pytest "$@"
rc=$?
if [ "$rc" -eq 5 ]; then
    echo "ci/pytest.sh: pytest collected no tests (exit 5) -- failing" >&2
    exit 1
fi
exit "$rc"
