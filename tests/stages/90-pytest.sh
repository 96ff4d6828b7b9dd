#!/usr/bin/env bash
# The Python test suite (binding, CLI, gateway, encoders, FMUs, ST vectors). Runs last so that
# its summary is the closing line. pytest's exit 5 ("no tests collected") is reported, not hidden.
set -uo pipefail
# -P: without it `python -m` puts the checkout first on sys.path, and the source tree's
# rssr_core (no compiled _rssr_cffi) shadows the installed package. The hypothesis profile
# "ci" (tests/conftest.py) replays fixed examples instead of new random ones.
python -P -m pytest tests --hypothesis-profile=ci "$@"
status=$?
if [ "$status" -eq 5 ]; then
    echo "pytest collected no tests" >&2
fi
exit "$status"
