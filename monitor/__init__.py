"""monitor: scoring, crash-safe recording, the fault engine, reports and plots.

Public API (everything else is private):
- scoring (pure): CmommtScorer, BoxScorer
"""

from .scoring import BoxScorer, CmommtScorer

__all__ = ["BoxScorer", "CmommtScorer"]
