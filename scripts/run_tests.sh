#!/usr/bin/env bash
# Run the whole test suite inside the project environment. Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
exec python3 -m pytest test "$@"
