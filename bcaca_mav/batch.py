"""A fleet's missions planned in parallel: many start/goal pairs, or many maps.

The missions of a fleet file are checked before any is planned
(``config.load_fleet``). Each is then planned, built and written by a worker: a
process of this machine (``concurrent.futures.ProcessPoolExecutor``) by default,
or a worker of a Dask distributed cluster when given its scheduler's address.
Dask's scheduler is the engine for going past one machine; nothing here
schedules. Workers send back the files' contents and the caller writes them,
so a worker on another machine needs no shared disk.
"""

from __future__ import annotations

import csv
import io
import logging
import os
import tempfile
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import TypeVar

from bcaca_mav.config import FleetEntry
from bcaca_mav.errors import BcacaMavError, ConfigError, LinkError

log = logging.getLogger(__name__)

T = TypeVar("T")

#: How long to wait for a Dask scheduler to answer.
DASK_CONNECT_TIMEOUT_S = 10.0


@dataclass(frozen=True)
class BatchOutcome:
    """What became of one mission. ``files``: name -> content of each file written
    (empty when it failed); ``error``: why it failed (no path, a turn it may not
    fly...), empty on success."""

    name: str
    planner: str
    success: bool
    length_cells: float | None
    length_m: float | None
    turns: int | None
    mission_items: int | None
    plan_time_s: float
    worker: str
    files: dict[str, bytes] = field(default_factory=dict)
    error: str = ""


def plan_entry(entry: FleetEntry, fmt: str) -> BatchOutcome:
    """Plan, build and write one mission as ``fmt`` (in a worker)."""
    from bcaca_mav.workflow import export_mission, plan_mission

    config = entry.config
    started = time.perf_counter()
    cell_m = config.geo.cell_size_m if config.geo is not None else None
    result = None
    try:
        result = plan_mission(config)
        plan_time_s = time.perf_counter() - started
        with tempfile.TemporaryDirectory(prefix="bcaca-batch-") as tmp:
            written = export_mission(config, fmt, Path(tmp) / f"{entry.name}.{fmt}", result=result)
            files = {p.name: p.read_bytes() for p in written}
    except BcacaMavError as exc:  # no path, a turn the vehicle may not fly, no geo section...
        files, error = {}, str(exc)
        plan_time_s = time.perf_counter() - started
    else:
        error = ""
    ok = not error
    planned = result is not None and result.success
    return BatchOutcome(
        name=entry.name,
        planner=config.planner,
        success=ok,
        plan_time_s=plan_time_s,
        worker=_worker_name(),
        length_cells=result.length_cells if planned else None,
        length_m=result.length_cells * cell_m if planned and cell_m is not None else None,
        turns=result.turns if planned else None,
        mission_items=_count_items(files, fmt) if ok else None,
        files=files,
        error=error,
    )


def run_batch(
    entries: Sequence[FleetEntry],
    fmt: str,
    *,
    workers: int | None = None,
    dask_address: str | None = None,
    on_done: Callable[[BatchOutcome], None] | None = None,
) -> list[BatchOutcome]:
    """Every entry planned by the pool (``workers`` processes; default: one per
    core) or by the Dask cluster at ``dask_address``; the outcomes in the
    entries' order. ``on_done`` hears of each as it finishes."""
    return map_entries(partial(plan_entry, fmt=fmt), entries, workers=workers, dask_address=dask_address, on_done=on_done)


def map_entries(
    job: Callable[[FleetEntry], T],
    entries: Sequence[FleetEntry],
    *,
    workers: int | None = None,
    dask_address: str | None = None,
    on_done: Callable[[T], None] | None = None,
) -> list[T]:
    """``job`` run on every entry by the pool or the Dask cluster (as run_batch);
    its results in the entries' order. ``job`` must pickle (a module-level
    function, or a functools.partial of one) and catch its own expected failures."""
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    with _executor(workers, dask_address) as executor:
        futures = {executor.submit(job, entry): i for i, entry in enumerate(entries)}
        outcomes: list[T | None] = [None] * len(entries)
        for future in as_completed(futures):
            outcome = future.result()
            outcomes[futures[future]] = outcome
            if on_done is not None:
                on_done(outcome)
    return [o for o in outcomes if o is not None]


@contextmanager
def _executor(workers: int | None, dask_address: str | None):
    if dask_address is None:
        with ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1) as pool:
            yield pool
        return
    client = connect_dask(dask_address)
    try:
        yield client.get_executor()
    finally:
        client.close()


def connect_dask(address: str):
    """A client of the Dask scheduler at ``address`` (tcp://HOST:PORT)."""
    try:
        from distributed import Client
    except ImportError:
        raise ConfigError("--dask needs the dask extra: pip install 'bcaca-mav[dask]'") from None
    if not address.startswith(("tcp://", "tls://", "ucx://", "inproc://")):
        raise ConfigError(f"--dask: {address!r} is not a scheduler address; use tcp://HOST:PORT")
    try:
        return Client(address, timeout=DASK_CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise LinkError(f"--dask: cannot reach the Dask scheduler at {address} ({exc})") from None
    except ValueError as exc:
        raise ConfigError(f"--dask: {address!r} is not a scheduler address ({exc})") from None


def write_outcomes(outcomes: Sequence[BatchOutcome], out_dir: Path) -> list[Path]:
    """Each mission's files, then ``summary.csv``; the paths written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for outcome in outcomes:
        for name, content in outcome.files.items():
            path = out_dir / name
            path.write_bytes(content)
            written.append(path)
    summary = out_dir / "summary.csv"
    summary.write_text(summary_csv(outcomes), encoding="utf-8")
    return written + [summary]


SUMMARY_COLUMNS = (
    "name",
    "planner",
    "success",
    "length_cells",
    "length_m",
    "turns",
    "mission_items",
    "plan_time_s",
    "worker",
    "files",
    "error",
)


def summary_csv(outcomes: Sequence[BatchOutcome]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(SUMMARY_COLUMNS)
    for o in outcomes:
        writer.writerow(
            [
                o.name,
                o.planner,
                o.success,
                _num(o.length_cells, 4),
                _num(o.length_m, 1),
                _num(o.turns),
                _num(o.mission_items),
                f"{o.plan_time_s:.4f}",
                o.worker,
                " ".join(o.files),
                o.error,
            ]
        )
    return buffer.getvalue()


def _num(value, digits: int = 0) -> str:
    if value is None:
        return ""
    return f"{value:.{digits}f}" if digits else str(value)


def _count_items(files: dict[str, bytes], fmt: str) -> int | None:
    """Mission items in the main file written, for the summary."""
    if fmt not in ("plan", "waypoints"):
        return None
    from bcaca_mav.mission.summary import read_mission_file

    with tempfile.TemporaryDirectory(prefix="bcaca-batch-") as tmp:
        name = next(n for n in files if n.endswith(f".{fmt}") and ".fence." not in n and ".rally." not in n)
        path = Path(tmp) / name
        path.write_bytes(files[name])
        return len(read_mission_file(path).items)


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"pid {os.getpid()}"
