"""What a run returns: :class:`RunResult`, the record and how the run ended."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import List, Optional

import numpy as np

__all__ = ["RunResult"]


@dataclass
class RunResult:
    scenario: object                   # cosim.formats.scenario.Scenario
    names: List[str]                   # recorded 'instance.variable'
    units: List[Optional[str]]
    time: np.ndarray                   # [s], rows recorded
    data: np.ndarray                   # (rows, len(names))
    status: str                        # "completed" or "failed"
    error: Optional[str]
    t_end: float                       # last communication point reached [s]
    wall_time_s: float                 # stepping only (initialisation excluded)
    setup_time_s: float
    order: List[str]
    algorithm: str
    coupling: str
    warnings: List[str] = field(default_factory=list)
    unconnected: List[str] = field(default_factory=list)
    profile: Optional[dict] = None
    iterations: Optional[List[int]] = None
    interrupted: bool = False          # stopped by Ctrl-C (SIGINT) or SIGTERM
    signal: Optional[int] = None       # which one (signal.SIGINT or signal.SIGTERM)
    csv: Optional[Path] = None         # the file the record was streamed to
    record_error: Optional[OSError] = None   # writing the CSV failed (the record is whole)
    notes: List[str] = field(default_factory=list)   # where results went instead
    loop: str = "python"               # what stepped: "kernel" (C) or "python (why)"
    real_time: Optional[dict] = None   # real-time pacing: factor and lateness (steering.Pacer)
    overrides: List[dict] = field(default_factory=list)   # live overrides: t, name, value

    @property
    def completed(self) -> bool:
        return self.status == "completed"

    @property
    def simulated_s(self) -> float:
        return self.t_end - self.scenario.simulation.start

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second (> 1: faster than real time)."""
        return self.simulated_s / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def column(self, key: str) -> np.ndarray:
        return self.data[:, self.names.index(key)]
