"""The README's screenshot of the run report, and the examples' report sizes and load times.

``python -m benchmarks.report_screenshot`` writes ``report.html`` for the run, check and
drift examples into a temporary folder, loads each in headless Chromium (the browser
helper of the tests, :mod:`tests.report.browser`), prints its size and the seconds until
every plot was drawn, and saves the run report's screenshot, a few frames into the
animation, to ``docs/figures/report_run.png``.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tests.report.browser import chromium, missing, open_page

ROOT = Path(__file__).resolve().parent.parent
SHOT = ROOT / "docs" / "figures" / "report_run.png"
RUNS = {
    "run examples/panda_circle.toml": ["run", "examples/panda_circle.toml"],
    "run examples/three_link_circle.toml": ["run", "examples/three_link_circle.toml"],
    "check examples/ppr_check.toml": ["check", "examples/ppr_check.toml"],
    "drift examples/three_link_circle.toml --starts 30 --cycles 2": [
        "drift", "examples/three_link_circle.toml", "--starts", "30", "--cycles", "2",
    ],
}  # fmt: skip


def main() -> None:
    reason = missing()
    if reason is not None:
        raise SystemExit(f"no browser: {reason}")
    with tempfile.TemporaryDirectory() as tmp, chromium(1280, 900) as driver:
        for k, (name, argv) in enumerate(RUNS.items()):
            out = Path(tmp) / f"r{k}"
            command = [sys.executable, "-m", "repik", *argv, "--out", str(out)]
            subprocess.run([*command, "--report", "--no-figures", "--quiet"], check=True)
            page = out / "report.html"
            seconds = open_page(driver, page)
            size = page.stat().st_size / 2**20
            print(f"{name}: report.html {size:.2f} MiB, plots drawn in {seconds:.2f} s")
            if k == 0:
                driver.execute_script(
                    "Plotly.animate('plot-arm', ['40'], {mode: 'immediate',"
                    " frame: {duration: 0, redraw: true}, transition: {duration: 0}})"
                )
                driver.execute_script("document.getElementById('plot-arm').scrollIntoView()")
                time.sleep(1.0)
                SHOT.parent.mkdir(parents=True, exist_ok=True)
                SHOT.write_bytes(driver.get_screenshot_as_png())
                print(f"wrote {SHOT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
