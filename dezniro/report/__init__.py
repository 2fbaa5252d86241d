"""Looking at runs: ``report.html`` in every run folder and ``index.html`` in the folder of runs."""

from dezniro.report.index import write_index
from dezniro.report.page import write_report

__all__ = ["write_index", "write_report"]
