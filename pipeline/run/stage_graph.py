"""The dependency graph of resolved stages, shared by the recheck, the Ray launcher and the
make rules' order: which stages make a stage's inputs, which are stale, which a set of
stages needs, and running stages as soon as what they need is done.

Standard library only.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait

from pipeline.grid.stage_spec import StageSpec

Needs = dict[str, tuple[str, ...]]


class GraphError(RuntimeError):
    """Stages that wait for each other, or a need that no stage meets."""


def stage_needs(stages: Iterable[StageSpec]) -> Needs:
    """For each stage (in dependency order), the keys of the earlier stages that make its
    inputs; inputs no stage makes are committed files."""
    made_by: dict[str, str] = {}
    needs: Needs = {}
    for stage in stages:
        needs[stage.key] = tuple(sorted({made_by[p] for p in stage.inputs if p in made_by}))
        made_by.update(dict.fromkeys(stage.targets, stage.key))
    return needs


def with_prerequisites(keys: Iterable[str], needs: Needs) -> set[str]:
    """`keys` and, transitively, every stage they need."""
    wanted = set(keys)
    todo = list(wanted)
    while todo:
        for need in needs[todo.pop()]:
            if need not in wanted:
                wanted.add(need)
                todo.append(need)
    return wanted


def stale_keys(order: Sequence[str], needs: Needs, fresh: Callable[[str], bool]) -> set[str]:
    """The stages make would run: one not `fresh`, or one needing a stale stage (`order`
    lists dependencies first)."""
    stale: set[str] = set()
    for key in order:
        if any(n in stale for n in needs[key]) or not fresh(key):
            stale.add(key)
    return stale


def run_when_ready(order: Sequence[str], needs: Needs, workers: int,
                   run: Callable[[str], None]) -> None:
    """`run(key)` for every stage once the stages it needs (among `order`) have finished,
    `workers` at a time; the first failure stops the rest (those running finish) and is
    raised."""
    done: set[str] = set()
    inside = set(order)
    pending = list(order)
    with ThreadPoolExecutor(max_workers=workers) as pool:
        running: dict[Future, str] = {}
        while pending or running:
            for key in [k for k in pending if {n for n in needs[k] if n in inside} <= done]:
                if len(running) >= workers:
                    break
                pending.remove(key)
                running[pool.submit(run, key)] = key
            if not running:
                raise GraphError(f"stages wait for each other: {pending[0]}")
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in finished:
                key = running.pop(future)
                future.result()  # a failure stops here; the pool lets the others finish
                done.add(key)
