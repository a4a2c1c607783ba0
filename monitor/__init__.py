"""monitor: scoring, crash-safe recording, the fault engine, reports and plots.

Public API (everything else is private):
- scoring (pure): CmommtScorer, BoxScorer
- recording: RecordWriter, read_records, scan (ScanResult), trace_main (`swarm trace`)
"""

from ._record import RecordWriter, ScanResult, read_records, scan
from ._trace import trace_main
from .scoring import BoxScorer, CmommtScorer

__all__ = ["BoxScorer", "CmommtScorer", "RecordWriter", "ScanResult", "read_records", "scan", "trace_main"]
