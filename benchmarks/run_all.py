"""Run every benchmark: ``python -m benchmarks.run_all`` from the repository root."""

from __future__ import annotations

from benchmarks import control_rate, drift_map


def main() -> None:
    control_rate.main([])
    print()
    drift_map.main([])


if __name__ == "__main__":
    main()
