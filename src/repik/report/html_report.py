"""The interactive report of each command: :func:`run_report` and its siblings give the
text of ``report.html`` (:mod:`repik.report.html_page`) from the command's result.

Every page opens with the headline table the terminal prints
(:mod:`repik.report.table`) and the input file as read, then the command's plots.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from repik.report.html_page import page_html

if TYPE_CHECKING:
    from repik.experiment.check import CheckReport
    from repik.experiment.design_file import AnyRun
    from repik.experiment.drift import DriftMap
    from repik.experiment.run import ExperimentResult

REPORT_NAME = "report.html"


def run_report(result: ExperimentResult) -> str:
    """The page of ``repik run``: :func:`repik.report.html_run.run_plots`."""
    from repik.report.html_arm import SCRIPT
    from repik.report.html_run import run_plots
    from repik.report.table import run_table

    experiment = result.experiment
    title = f"repik run: {experiment.manipulator.name}, {len(experiment.controls)} control(s)"
    plots = run_plots(result)
    return page_html(title, run_table(result), experiment.raw, experiment.source, plots, SCRIPT)


def drift_report(result: DriftMap) -> str:
    """The page of ``repik drift``: :func:`repik.report.html_drift.drift_plots`."""
    from repik.report.html_drift import CLICK_SCRIPT, drift_plots
    from repik.report.table import drift_table

    experiment = result.experiment
    title = f"repik drift: {experiment.manipulator.name}, {len(result.starts)} start(s)"
    return page_html(
        title,
        drift_table(result),
        experiment.raw,
        experiment.source,
        drift_plots(result),
        CLICK_SCRIPT,
    )


def design_report(run: AnyRun) -> str:
    """The page of ``repik design``: :func:`repik.report.html_design.design_plots`."""
    from repik.report.html_design import design_plots
    from repik.report.table import design_table

    spec = run.spec
    title = f"repik design: {spec.manipulator.name}"
    return page_html(title, design_table(run), spec.raw, spec.source, design_plots(run))


def check_report(report: CheckReport) -> str:
    """The page of ``repik check``: :func:`repik.report.html_check.check_plots`."""
    from repik.report.html_check import check_plots
    from repik.report.table import check_table

    spec = report.spec
    title = f"repik check: {spec.name} on {spec.manipulator.name}"
    return page_html(title, check_table(report), spec.raw, spec.source, check_plots(report))
