"""monitor: scoring, crash-safe recording, the fault engine, reports and plots.

Public API (everything else is private):
- scoring (pure): CmommtScorer, BoxScorer
- recording: RecordWriter, read_records, scan (ScanResult), trace_main (`swarm trace`);
  message_from_record (a trace record's message again)
- faults (pure): FaultSchedule, FaultPlan, FaultError, validate_fault, link_rules; fault_main (`swarm fault`)
- reports (pure): RunObserver, build_report, assess, assess_crashes, assess_deadlines, assess_lockstep_misses, with_verdict, write_plots, write_report_and_plots;
  rebuild_report (report.json from a run folder's trace.rec: `swarm report`); plot_main (`swarm plot`),
  plot_motivation (one motivation plot)
- trace properties (pure): Trace (what a test asserts of a run), records_of_sim (an in-process run as records)
- ``monitor.foxglove``: the Foxglove topics the live view serves and the MCAP export writes
  (/scene, /observed_fraction, /motivation), one module for both
- the process: main (`python -m monitor`)
"""

from ._faults import FaultError, FaultPlan, FaultSchedule, link_rules, validate_fault
from ._plots import plot_motivation, write_plots, write_report_and_plots
from ._properties import Trace, records_of_sim
from ._record import RecordWriter, ScanResult, TraceLocked, read_records, scan
from ._replay import message_from_record, rebuild_report
from ._replot import plot_main
from ._trace import damage_lines, trace_main
from .report import RunObserver, assess, assess_crashes, assess_deadlines, assess_lockstep_misses, build_report, with_verdict
from .scoring import BoxScorer, CmommtScorer


def main(argv=None) -> int:
    from ._main import main as _main

    return _main(argv)


def fault_main(argv=None) -> int:
    from ._fault_cli import fault_main as _fault_main

    return _fault_main(argv)


__all__ = [
    "BoxScorer", "CmommtScorer",
    "RecordWriter", "ScanResult", "read_records", "scan", "trace_main",
    "FaultError", "FaultPlan", "FaultSchedule", "link_rules", "validate_fault", "fault_main",
    "RunObserver", "build_report", "write_plots", "write_report_and_plots", "main",
    "TraceLocked", "damage_lines", "assess", "assess_crashes", "assess_deadlines", "assess_lockstep_misses", "with_verdict", "rebuild_report",
    "message_from_record", "plot_main", "plot_motivation", "Trace", "records_of_sim",
]
