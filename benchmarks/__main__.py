"""``python -m benchmarks``: every benchmark against Pinocchio (the test extra)."""

import importlib.util
import sys

if importlib.util.find_spec("pinocchio") is None:
    sys.exit(
        "benchmarks: the peer library Pinocchio is missing; install the test extra first: "
        "pip install -e '.[test]'"
    )

from benchmarks.run_all import main  # after the check above

main()
