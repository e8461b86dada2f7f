"""First use after installing: ``repik drift`` with an empty kernel cache (issue 19).

Runs ``repik drift examples/panda_circle.toml --starts 1000 --cycles 1`` (both of its
controls, figures included) as a child process with ``NUMBA_CACHE_DIR`` set to a fresh
empty folder, so that numba compiles every kernel the command needs, ``--repeats``
times; then once more on the cache the last cold run filled (the second use). Prints
each run's wall time and the child's CPU time (user + system), and the cold runs'
compiled functions and specialisations (numba's cache index and data files: one index
per function, one data file per compiled signature).
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks._common import machine

ROOT = Path(__file__).resolve().parents[1]
COMMAND = ["drift", "examples/panda_circle.toml", "--starts", "1000", "--cycles", "1"]


def run(src: Path, cache: Path, out: Path) -> tuple[float, float]:
    """Wall and CPU seconds of one ``repik drift`` child of the sources ``src`` using the
    kernel cache ``cache``."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(src), env.get("PYTHONPATH")]))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    clock = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "repik", *COMMAND, "--out", str(out), "--quiet"],
        cwd=ROOT,
        env=env,
        check=True,
        stdout=subprocess.DEVNULL,
    )
    wall = time.perf_counter() - clock
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=2, help="cold runs (default: 2)")
    parser.add_argument(
        "--src",
        type=Path,
        default=ROOT / "src",
        help="the repik sources to run (default: this checkout's; another checkout's src "
        "for a before/after in one sitting)",
    )
    args = parser.parse_args()
    print(machine())
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    print(f"repik {' '.join(COMMAND)} from {args.src}, empty NUMBA_CACHE_DIR:")
    with tempfile.TemporaryDirectory() as folder:
        cache = Path(folder)
        for k in range(args.repeats):
            cache = Path(folder) / f"cache{k}"
            cache.mkdir()
            wall, cpu = run(args.src, cache, Path(folder) / f"cold{k}")
            functions, compiled = len(list(cache.rglob("*.nbi"))), len(list(cache.rglob("*.nbc")))
            print(
                f"  cold: {wall:6.1f} s wall, {cpu:6.1f} s CPU, {functions} functions "
                f"({compiled} specialisations) compiled into the cache"
            )
        wall, cpu = run(args.src, cache, Path(folder) / "warm")
        print(f"  warm (the cache above): {wall:6.1f} s wall, {cpu:6.1f} s CPU")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
