"""hybridsim: hybrid-system simulation with exact event location.

The engine is Rust (the ``hybridsim`` crate); this package runs its scenario
files from Python and hands the results back as NumPy arrays.

>>> import hybridsim
>>> r = hybridsim.run("models/parking-exact.json")      # doctest: +SKIP
>>> r.summary["switches"], r.summary["sigma"]           # doctest: +SKIP
(5, [1.0, 1.0])

``run(scenario, **fields)`` takes a path, a JSON string or a dict; keyword
arguments replace fields as ``hybridsim run --set`` does (``t_end=100``,
``x0=[...]``); a ``__`` in a keyword is a dot (``solver__rtol=1e-10`` is
``solver.rtol``), a trailing ``_`` is dropped (``lambda_=0.5``), and
``set={"candidates.box[0][1]": 2.0}`` takes any path. ``sweep(base, vary)``
runs many at once on all cores. Bad input raises :class:`ScenarioError`,
whose message names the file and the field; a run that fails (Zeno
behaviour, a step-size failure, ...) returns its outcome and does not
raise.
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, Iterable, List, Mapping, Optional, Tuple, Union

import numpy as np

from . import _hybridsim
from ._hybridsim import ScenarioError

__all__ = ["run", "run_record", "sweep", "scenario_schema", "Result", "SweepResult", "ScenarioError"]

Scenario = Union[str, "os.PathLike[str]", Mapping[str, Any]]


def _source(scenario: Scenario) -> Tuple[str, str, str]:
    """(kind, source, label) for the extension: a path, or JSON text."""
    if isinstance(scenario, Mapping):
        return "json", json.dumps(scenario), "<dict>"
    if isinstance(scenario, os.PathLike):
        return "path", os.fspath(scenario), ""
    if isinstance(scenario, str):
        if scenario.lstrip().startswith("{"):
            return "json", scenario, "<string>"
        return "path", scenario, ""
    raise TypeError(f"scenario: expected a path, a JSON string or a dict, found {type(scenario).__name__}")


def _field(name: str) -> str:
    """A keyword argument as a path: ``a__b`` is ``a.b``, a trailing ``_`` goes."""
    if name.endswith("_") and not name.endswith("__"):
        name = name[:-1]
    return name.replace("__", ".")


def _overrides(set: Optional[Mapping[str, Any]], fields: Mapping[str, Any]) -> List[Tuple[str, str]]:
    pairs = [(str(k), v) for k, v in (set or {}).items()]
    pairs += [(_field(k), v) for k, v in fields.items()]
    out = []
    for path, value in pairs:
        if isinstance(value, np.ndarray):
            value = value.tolist()
        elif isinstance(value, np.generic):
            value = value.item()
        try:
            out.append((path, json.dumps(value, allow_nan=False)))
        except (TypeError, ValueError) as e:
            raise ScenarioError(f"override `{path}`: {e}") from None
    return out


class Result:
    """One run: samples as NumPy arrays, events, outcome, statistics.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times.
    j : ndarray of int64, shape (n,)
        Jump counters (hybrid time is ``(t, j)``).
    y : ndarray, shape (n, dim)
        States (the kept components with ``output.components``).
    state_names : list of str
        The columns of ``y``.
    mode : ndarray of str, shape (n,)
        The mode in force at each sample (a location's name, else the mode
        as compact JSON).
    kind : ndarray of str, shape (n,)
        Each sample's origin: ``start``, ``step``, ``grid``, ``refine``,
        ``pre_jump``, ``post_jump``.
    events : list of dict
        The event log (``t``, ``j``, ``kind``, ``cause``, ``guards``,
        ``from``, ``to``, ``y_minus``, ``y_plus``).
    outcome : dict
        ``status`` (``completed``, ``stopped``, ``zeno``, ``chattering``,
        ``error``), ``t``, and ``t_accumulation`` or ``message`` where they
        apply.
    stats : dict
        The engine's counters (``rhs_evals``, ``steps_accepted``, ...,
        ``wall_s``).
    summary : dict
        The model's own fields (the supervisor's ``switches``,
        ``last_switch_t``, ``sigma``, ``norm_x_u``, ...).
    final : dict
        The final point: ``t``, ``j``, ``x``, ``mode`` and the model's final
        fields.
    report : dict
        The whole JSON document of ``hybridsim run --json``.
    """

    def __init__(self, out: "_hybridsim.RunOutput") -> None:
        self._out = out
        self.t: np.ndarray = out.t
        self.j: np.ndarray = out.j
        self.y: np.ndarray = out.y
        self.state_names: List[str] = list(out.state_names)
        self.report: Dict[str, Any] = json.loads(out.report_json)
        self.events: List[Dict[str, Any]] = self.report["events"]
        self.outcome: Dict[str, Any] = self.report["outcome"]
        self.stats: Dict[str, Any] = self.report["stats"]
        self.final: Dict[str, Any] = self.report["final"]
        common = {"scenario", "model", "description", "outcome", "events", "final", "stats"}
        summary = {k: v for k, v in self.report.items() if k not in common}
        summary.update({k: v for k, v in self.final.items() if k not in {"t", "j", "x", "mode"}})
        self.summary: Dict[str, Any] = summary

    @property
    def mode(self) -> np.ndarray:
        return np.asarray(self._out.modes, dtype=object)[self._out.mode_index].astype(str)

    @property
    def kind(self) -> np.ndarray:
        return np.asarray(self._out.kinds)[self._out.kind_index]

    @property
    def status(self) -> str:
        return self.outcome["status"]

    def at(self, t: float) -> np.ndarray:
        """``y(t)`` anywhere in the run (the right limit at a jump); needs
        ``output.dense = true`` in the scenario (or ``output__dense=True``)."""
        if not self._out.has_dense:
            raise ValueError("at(t) needs the interpolants: run with output.dense = true (output__dense=True)")
        y = self._out.at(float(t))
        if y is None:
            raise ValueError(f"t = {t} is outside the run")
        return y

    def at_left(self, t: float) -> np.ndarray:
        """``y(t⁻)``, the left limit at a jump (needs ``output.dense``)."""
        if not self._out.has_dense:
            raise ValueError("at_left(t) needs the interpolants: run with output.dense = true")
        y = self._out.at_left(float(t))
        if y is None:
            raise ValueError(f"t = {t} is outside the run")
        return y

    def plot(self, ax=None, components: Optional[Iterable[Union[int, str]]] = None):
        """The columns (states, then outputs) against t with the jumps marked
        (matplotlib): the first 12, or ``components`` (names or indices)."""
        try:
            import matplotlib.pyplot as plt
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("Result.plot needs matplotlib: pip install matplotlib") from e
        if ax is None:
            _, ax = plt.subplots()
        if components is None:
            idx = list(range(self.y.shape[1]))[:12]
        else:
            idx = []
            for c in components:
                if isinstance(c, str):
                    if c not in self.state_names:
                        raise ValueError(f"no column is named {c!r}; the columns are {', '.join(self.state_names)}")
                    idx.append(self.state_names.index(c))
                else:
                    idx.append(int(c))
        for i in idx:
            ax.plot(self.t, self.y[:, i], label=self.state_names[i] if i < len(self.state_names) else f"y{i}")
        for k, e in enumerate(self.events):
            ax.axvline(e["t"], color="0.6", lw=0.8, ls=":", label="jump" if k == 0 else None)
        ax.set_xlabel("t")
        ax.set_title(f"{self.report.get('model')}: {self.status}, {len(self.events)} events")
        ax.legend(loc="best", fontsize="small")
        return ax

    def _repr_html_(self) -> str:
        rows = [
            ("model", self.report.get("model")),
            ("outcome", self.status + (f": {self.outcome['message']}" if "message" in self.outcome else "")),
            ("events", len(self.events)),
            ("samples", len(self.t)),
            ("states", self.y.shape[1]),
            ("RHS evaluations", self.stats.get("rhs_evals")),
            ("steps", self.stats.get("steps_accepted")),
        ]
        for k in ("switches", "last_switch_t", "sigma", "norm_x_u"):
            if k in self.summary:
                rows.append((k, self.summary[k]))
        import html

        body = "".join(f"<tr><th style='text-align:left'>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>" for k, v in rows)
        return f"<table>{body}</table>"

    def __repr__(self) -> str:
        return f"<hybridsim.Result {self.report.get('model')}: {self.status}, {len(self.events)} events, {len(self.t)} samples>"


def run(
    scenario: Scenario, /, set: Optional[Mapping[str, Any]] = None, *, strict: bool = False, **fields: Any
) -> Result:
    """Runs a scenario: a path, a JSON string or a dict, with fields replaced
    (``t_end=100``, ``solver__rtol=1e-10``, ``set={"x0[0]": 1.5}``).

    A replaced field that changes nothing (``parameters__Qpp`` where no
    expression reads ``Qpp``) raises :class:`ScenarioError`; the scenario's
    own warnings (an unused parameter) are in ``Result.report["warnings"]``,
    and are errors with ``strict=True``. The GIL is released while the
    engine runs. Raises :class:`ScenarioError` for bad input; a failed run is
    reported in ``Result.outcome``.
    """
    kind, source, label = _source(scenario)
    return Result(_hybridsim.run(kind, source, label, _overrides(set, fields), strict))


def run_record(
    scenario: Scenario, /, set: Optional[Mapping[str, Any]] = None, *, strict: bool = False, **fields: Any
) -> Dict[str, Any]:
    """Runs a scenario and returns what a sweep keeps of it (a ``runs.jsonl``
    record: ``set``, ``status``, ``jumps``, ``final``, ``fields``,
    ``stats``), for maps over a cluster (Dask) that should equal
    :func:`sweep`. ``strict`` as for :func:`run`."""
    kind, source, label = _source(scenario)
    return json.loads(_hybridsim.run_record(kind, source, label, _overrides(set, fields), strict))


class SweepResult(list):
    """The records of a sweep, in run order (a list of dicts)."""

    def to_pandas(self):
        """The records as a pandas DataFrame (nested fields flattened with
        dots, as ``pandas.json_normalize`` does)."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("to_pandas needs pandas: pip install pandas") from e
        return pd.json_normalize(list(self))


def sweep(
    base: Scenario,
    vary: List[Mapping[str, Any]],
    jobs: Optional[int] = None,
    combine: str = "product",
    seed: int = 0,
) -> SweepResult:
    """Runs ``base`` with the fields of ``vary`` varied, in parallel on
    ``jobs`` threads (default: all cores); as ``hybridsim sweep``.

    ``vary`` entries: ``{"path": "x0", "values": [...]}``,
    ``{"path": ..., "linspace": [a, b, n]}``, ``{"path": ..., "logspace": [a, b, n]}``,
    ``{"path": ..., "uniform": [low, high], "n": n}``; ``combine`` is
    ``"product"`` or ``"zip"``; ``seed`` seeds the random draws. The records
    do not depend on ``jobs``.
    """
    if isinstance(base, Mapping):
        base_doc: Any = dict(base)
        base_dir = os.getcwd()
    else:
        kind, source, _ = _source(base)
        if kind == "json":
            base_doc = json.loads(source)
            base_dir = os.getcwd()
        else:
            path = os.path.abspath(source)
            base_doc, base_dir = os.path.basename(path), os.path.dirname(path)
    vary = [{k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in dict(e).items()} for e in vary]
    doc = {"base": base_doc, "vary": vary, "combine": combine, "seed": seed}
    if jobs is not None and jobs < 1:
        raise ValueError(f"jobs must be at least 1, found {jobs}")
    return SweepResult(json.loads(_hybridsim.run_sweep(json.dumps(doc), base_dir, jobs)))


def scenario_schema() -> Dict[str, Any]:
    """The JSON Schema (draft 2020-12) of scenario files: the common fields
    and every built-in model's own, as ``hybridsim schema`` prints it (for
    ``jsonschema``, editors and form generators). The loader checks more
    than a schema can say (value domains, state names); it stays the
    authority."""
    return json.loads(_hybridsim.scenario_schema())
