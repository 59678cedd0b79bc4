"""Type stubs of the extension module under `hybridsim` (Rust, PyO3)."""

from typing import List, Optional, Tuple

import numpy as np
import numpy.typing as npt

class ScenarioError(ValueError):
    """A scenario or sweep that cannot run: the message names the file, the
    field and what was expected."""

class RunOutput:
    """One finished run: arrays that own the engine's vectors, and the report."""

    t: npt.NDArray[np.float64]
    j: npt.NDArray[np.int64]
    y: npt.NDArray[np.float64]
    kind_index: npt.NDArray[np.uint8]
    kinds: List[str]
    mode_index: npt.NDArray[np.int64]
    modes: List[str]
    state_names: List[str]
    report_json: str
    has_dense: bool
    def at(self, t: float) -> Optional[npt.NDArray[np.float64]]: ...
    def at_left(self, t: float) -> Optional[npt.NDArray[np.float64]]: ...

def run(kind: str, source: str, label: str, overrides: List[Tuple[str, str]]) -> RunOutput:
    """Runs a scenario (`kind` "path" or "json"); overrides are (path, JSON) pairs."""

def run_record(kind: str, source: str, label: str, overrides: List[Tuple[str, str]]) -> str:
    """The record a sweep keeps of one run, as JSON text."""

def run_sweep(doc: str, base_dir: str, jobs: Optional[int] = None) -> str:
    """Runs a sweep document; the records in run order as a JSON array."""

def scenario_schema() -> str: ...
