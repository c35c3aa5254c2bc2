"""One sitting of a resumable profile: `python -m pipeline.run.sitting --profile table2 --until
12:50 [--jobs 2] [--commit]` (`make sitting PROFILE=table2 UNTIL=12:50`).

It keeps `--jobs` CPU threads busy with run stages, each as `make PROFILE=P <its target>` at
low priority (make brings its inputs and the stage before it up to date), choosing among the
stages that can start (pipeline.run.status: their earlier stages done) the longest whose
estimate, times `--pace`, ends before `--until` and whose threads are free
(pipeline.grid.kinds.threads: a vectorised IQL stage takes all of them, an online stage one per
seed). With `--commit`, each run folder is committed alone
(`git commit -- <run folder>`) once its last stage finishes; a finished earlier stage whose
later stage is still to come is held back, so that its resume state (SB3's replay buffer,
about 10 MB) does not enter the history, and is committed when the sitting ends without
the later stage. A sitting cut short thus keeps every finished stage, and the next sitting
resumes from the last committed checkpoint. It starts nothing once no stage fits, waits
for those running, and exits 1 if one failed (its make output is in
build/sitting/<profile>/<stage>.log).
"""

from __future__ import annotations

import datetime as dt
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from infra.cli import InputError, OneLineParser, UsageError, bounded_int, entry_point
from infra.paths import ROOT
from pipeline.grid.experiments import load_grid
from pipeline.grid.profiles import load_profile
from pipeline.run.status import DONE, StageState, ready, stage_states, stage_threads

POLL_SECONDS = 20
STAGE_NICE = 15  # the niceness of every stage a sitting starts (and of its session)


def pick(states: Sequence[StageState], running: set[str], minutes_left: float, slots: int,
         pace: float = 1.0,
         threads: Callable[[StageState], int] = lambda _: 1) -> list[StageState]:
    """The next stages to start: those that can start and are not running, longest first,
    whose estimate (minutes, times `pace`; a stage without one counts as too long) ends
    within `minutes_left`, as many as fit into `slots` free threads (`threads(stage)` each;
    a stage is never skipped for a shorter one that fits where it does not)."""
    fits = [s for s in ready(states) if s.stage.key not in running
            and s.seconds_left is not None and s.seconds_left * pace / 60 <= minutes_left]
    chosen: list[StageState] = []
    for state in fits:
        need = threads(state)
        if need > slots:
            break
        chosen.append(state)
        slots -= need
    return chosen


def deadline(text: str, now: dt.datetime) -> dt.datetime:
    """Today's (or, if already past, tomorrow's) HH:MM in local time; UsageError otherwise."""
    try:
        at = dt.datetime.combine(now.date(), dt.time.fromisoformat(text))
    except ValueError:
        raise UsageError(f"--until {text!r}: expected HH:MM") from None
    return at if at > now else at + dt.timedelta(days=1)


def commit(run_dir: str, message: str) -> str:
    """Commit one run folder alone; git's last line."""
    subprocess.run(["git", "add", "--", run_dir], cwd=ROOT, check=True)
    done = subprocess.run(["git", "commit", "-q", "-m", message, "--", run_dir], cwd=ROOT,
                          capture_output=True, text=True)
    if done.returncode != 0 and "nothing" not in done.stdout + done.stderr:
        raise InputError(f"git commit of {run_dir} failed: {done.stderr.strip()[-200:]}")
    return message


def start_stage(argv: Sequence[str], log: Path) -> subprocess.Popen:
    """Start one stage's command at niceness STAGE_NICE in a session of its own (so that
    stop_stages reaches every process it starts), its output to `log`. Where Linux shares
    CPU time between sessions first (autogroup), a process's niceness only ranks it within
    its session, so the new session gets STAGE_NICE too; else a stage would take as much
    CPU as the whole interactive session beside it."""
    with log.open("w") as handle:
        process = subprocess.Popen(["nice", "-n", str(STAGE_NICE), *argv], cwd=ROOT,
                                   stdout=handle, stderr=subprocess.STDOUT, env=make_env(),
                                   start_new_session=True)
    try:
        Path(f"/proc/{process.pid}/autogroup").write_text(str(STAGE_NICE))
    except OSError:
        pass  # no autogroup here: the niceness alone applies
    return process


def stop_stages(running: dict, grace_s: float = 30.0) -> None:
    """End the running stages: SIGTERM to each one's process group, SIGKILL to those still
    there after `grace_s` (a stage ended midway resumes from its last checkpoint)."""
    for process, _ in running.values():
        if process.poll() is None:
            try:
                os.killpg(process.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
    deadline_at = time.monotonic() + grace_s
    for process, _ in running.values():
        try:
            process.wait(timeout=max(deadline_at - time.monotonic(), 0.1))
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    for process, _ in running.values():  # what the stage left in its group
        try:
            os.killpg(process.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass


def later_stage_pending(state: StageState, states: Sequence[StageState]) -> bool:
    """Whether another stage writing the same run folder is not done yet."""
    return any(s.stage.run_dir == state.stage.run_dir and s.stage.key != state.stage.key
               and s.state != DONE for s in states)


def make_env() -> dict[str, str]:
    """This environment without a parent make's jobserver (each stage is a make of its own)."""
    return {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}


@entry_point
def main(argv: Sequence[str] | None) -> int:
    parser = OneLineParser(prog="python -m pipeline.run.sitting")
    parser.add_argument("--profile", required=True)
    parser.add_argument("--until", required=True, help="HH:MM by which every stage it "
                                                       "starts should have finished")
    parser.add_argument("--jobs", type=bounded_int(1, 64, "--jobs"), default=2,
                        help="CPU threads the stages may keep busy (default 2)")
    parser.add_argument("--pace", type=float, default=1.0,
                        help="factor on the status estimates (below 1 where they run long)")
    parser.add_argument("--commit", action="store_true",
                        help="commit each finished stage's run folder at once")
    args = parser.parse_args(argv)
    if not 0 < args.pace <= 10:
        raise UsageError("--pace must be in (0, 10]")
    profile, grid = load_profile(args.profile), load_grid()
    if not profile.get("resumable", False):
        raise UsageError(f"profile {args.profile} is not resumable: run make reproduce")
    end = deadline(args.until, dt.datetime.now())
    logs = ROOT / "build" / "sitting" / args.profile
    logs.mkdir(parents=True, exist_ok=True)
    running: dict[str, tuple[subprocess.Popen, StageState]] = {}
    failed: list[str] = []
    held: dict[str, list[str]] = {}
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    try:
        return sit(args, grid, profile, end, logs, running, failed, held)
    finally:
        if running:  # told to stop (SIGTERM, Ctrl-C): no stage trains on unsupervised
            print(f"stopping {', '.join(running)} (each resumes from its last checkpoint)",
                  file=sys.stderr, flush=True)
            stop_stages(running)
        busy = {str(state.stage.run_dir) for _, state in running.values()}
        for run_dir, keys in held.items():
            if run_dir in busy:
                print(f"not committed: {run_dir} ({', '.join(keys)}; its next stage was "
                      "interrupted, so commit it by hand after make status)", file=sys.stderr)
            else:
                print(commit(run_dir, f"{args.profile}: {', '.join(keys)}"), flush=True)


def sit(args, grid, profile, end: dt.datetime, logs, running: dict, failed: list[str],
        held: dict[str, list[str]]) -> int:
    """The sitting's loop; `held` collects finished stages whose commit waits."""
    need = stage_threads(grid, args.jobs)
    while True:
        for key, (process, state) in list(running.items()):
            if process.poll() is None:
                continue
            del running[key]
            states = stage_states(grid, profile)
            now_done = {s.stage.key: s.state for s in states}
            if process.returncode != 0 or now_done.get(key) != DONE:
                failed.append(key)
                print(f"error: {key} failed (log {logs / key}.log)", file=sys.stderr)
            elif args.commit:
                run_dir = str(state.stage.run_dir)
                keys = held.pop(run_dir, []) + [key.removeprefix("run-")]
                if later_stage_pending(state, states):
                    held[run_dir] = keys
                    print(f"finished {key}; its commit waits for the run's next stage",
                          flush=True)
                else:
                    print(commit(run_dir, f"{args.profile}: {', '.join(keys)}"), flush=True)
        left = (end - dt.datetime.now()).total_seconds() / 60
        if not failed:
            busy = sum(need(state) for _, state in running.values())
            for state in pick(stage_states(grid, profile), set(running), left,
                              args.jobs - busy, args.pace, need):
                process = start_stage(
                    ["make", "--no-print-directory", f"PROFILE={args.profile}",
                     state.stage.targets[0]], logs / f"{state.stage.key}.log")
                running[state.stage.key] = (process, state)
                print(f"started {state.stage.key} (estimate "
                      f"{state.seconds_left * args.pace / 60:.0f} min)", flush=True)
        if not running:
            break
        time.sleep(POLL_SECONDS)
    todo = [s for s in stage_states(grid, profile) if s.state != DONE]
    print(f"sitting over: {len(todo)} run stages left (make status PROFILE={args.profile})")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
