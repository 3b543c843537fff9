"""The run of a pipeline: each stage timed by one wrapper, and the records of what it built.

A stage is a function of its inputs returning ``(product, records)``; :meth:`Run.stage` times it
under its name, keeps its records and returns the product with the stage function's own type,
so a reader (and a type checker) follows each product from one stage to the next.
``Run.times[name]`` is exactly the time of that stage and ``Run.built`` lists what was built,
in order.

A :class:`Record` is data: the ``stage`` that built something and ``details`` (a dict of plain
values: numbers, strings, lists), with the one-line ``text`` that ``str()`` shows.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ParamSpec, TypeVar

#: the stages of a boundary value solve, in order (a time-dependent run adds system, spectrum
#: and integrate after operators; an estimate adds estimate)
STAGES: tuple[str, ...] = ("plan", "particles", "neighbours", "operators", "boundary", "solve")

P = ParamSpec("P")
T = TypeVar("T")


@dataclass(frozen=True)
class Record:
    """What one stage built: ``stage``, ``details`` (plain values) and the summary ``text``."""

    stage: str
    details: dict[str, Any]
    text: str

    def __str__(self) -> str:
        return self.text

    def as_dict(self) -> dict[str, Any]:
        """The record as JSON-ready data."""
        return {"stage": self.stage, "details": dict(self.details), "text": self.text}


@dataclass
class Run:
    """The times and records of one run's stages."""

    times: dict[str, float] = field(default_factory=dict)
    built: list[Record] = field(default_factory=list)
    started: float = field(default_factory=time.perf_counter)

    def stage(self, name: str, fn: Callable[P, tuple[T, list[Record]]], *args: P.args, **kwargs: P.kwargs) -> T:
        """Run stage `name` (``fn(*args, **kwargs)`` returning ``(product, records)``), time it
        and keep its records; returns the product."""
        t0 = time.perf_counter()
        product, records = fn(*args, **kwargs)
        self.times[name] = self.times.get(name, 0.0) + (time.perf_counter() - t0)
        self.built.extend(records)
        return product

    def finish(self) -> dict[str, float]:
        """The stage times with the ``total`` since the run started."""
        self.times["total"] = time.perf_counter() - self.started
        return self.times

    def records(self, stage: str) -> list[Record]:
        """The records of one stage."""
        return [r for r in self.built if r.stage == stage]
