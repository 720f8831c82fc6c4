"""One run's request: what `dualcrane run` is given, as one value that a sweep, a study or
a worker process can carry (`dualcrane.experiments.runner.run_one` runs it)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class RunRequest:
    """label: the run's name in summaries; scenario: a shipped run (Run03 ... Run38,
    Table2_..., Lab_..., Sea_...) or system: a system folder / .ssp, with parameter sets
    ``parameters`` and ``overrides`` ('instance.variable=value'); engine: 'fmpy' or
    'reference'; control: 'on' or 'off' (a shipped run's open-loop twin); stop_time and
    step (s): None = the run's own; algorithm of the master; record: 'instance.variable'
    names to record (fmpy engine; default all)."""

    label: str
    scenario: str | None = None
    system: str | None = None
    parameters: list = field(default_factory=list)
    overrides: list = field(default_factory=list)
    engine: str = "fmpy"
    control: str = "on"
    stop_time: float | None = None
    step: float | None = None
    algorithm: str = "gauss-seidel"
    record: list | None = None
