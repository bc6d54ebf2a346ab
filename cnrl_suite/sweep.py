"""Seed sweeps on Ray: one training run per seed, each a Ray task, resumed where a sweep was killed.

    from cnrl_suite import sweep

    result = sweep.run_sweep('train_selector', ['--network', 'multilevel', '--concepts', 'learned'],
                             seeds=range(10), out='runs/sweep')
    result.ran, result.failed

Seed S runs `python -m launch.<launcher> FLAGS --seed S --out OUT/seed-S` in a Ray task of
`cpus_per_seed` CPUs, its output in `OUT/seed-S/log.txt`. A seed whose folder holds a `result.json` is
finished and skipped; any other starts, and its launcher resumes its own run from its last checkpoint.
`launch.sweep` then summarizes the finished ones as `launch.plot_selector` (selectors, and
`launch.baselines --agent` seeds) or `launch.plot_concepts` (control concepts) does.
"""

import contextlib
import dataclasses
import importlib
import io
import os
import re
import time
import traceback
from typing import Dict, List, Optional, Sequence

from agents import ray_runtime
from cnrl_suite.training import runs

LAUNCHERS = ('train_selector', 'train_concept', 'baselines')
# Flags the sweep sets for each seed.
SWEEP_FLAGS = ('--seed', '--out', '--json')
LOG_FILE = 'log.txt'
SUMMARY_FILE = 'sweep.json'


def parse_seeds(text: str) -> List[int]:
    """'0-9', '3', '0,2,5-7' as a sorted list of distinct seeds."""
    seeds = set()
    for part in text.split(','):
        match = re.fullmatch(r'\s*(\d+)\s*(?:-\s*(\d+)\s*)?', part)
        if not match:
            raise ValueError(f"seeds are 'A-B' ranges or integers separated by commas, got {text!r}")
        low, high = int(match.group(1)), int(match.group(2) or match.group(1))
        if high < low:
            raise ValueError(f'the seed range {part.strip()!r} is empty')
        seeds.update(range(low, high + 1))
    return sorted(seeds)


def check_flags(launcher: str, flags: Sequence[str]) -> None:
    if launcher not in LAUNCHERS:
        raise ValueError(f'a sweep runs one of {LAUNCHERS}, got {launcher!r}')
    for flag in flags:
        if flag.split('=')[0] in SWEEP_FLAGS:
            raise ValueError(f'{flag.split("=")[0]} is set by the sweep for each seed; leave it out')
    if launcher == 'baselines' and not any(flag.split('=')[0] == '--agent' for flag in flags):
        raise ValueError('a sweep of baselines trains an agent: give --agent')


def seed_folder(out: str, seed: int) -> str:
    return os.path.join(out, f'seed-{seed}')


def is_finished(folder: str) -> bool:
    return os.path.exists(os.path.join(folder, runs.RESULT_FILE))


def seed_command(launcher: str, flags: Sequence[str], seed: int, folder: str) -> List[str]:
    """The launcher's arguments for one seed."""
    return list(flags) + ['--seed', str(seed), '--out', folder, '--no-progress']


def run_seed(launcher: str, flags: Sequence[str], seed: int, folder: str, cwd: str) -> Dict[str, object]:
    """Runs one seed's launcher in this process, its output into `folder/log.txt`; the Ray task.

    Returns {'seed', 'seconds', 'error'}: `error` is None, or what stopped the run (its traceback, or
    the launcher's own message for a bad flag).
    """
    if os.path.isdir(cwd):
        os.chdir(cwd)  # Relative paths in the flags mean what they meant where the sweep started.
    os.makedirs(folder, exist_ok=True)
    start, error = time.perf_counter(), None
    module = importlib.import_module(f'launch.{launcher}')
    with open(os.path.join(folder, LOG_FILE), 'a') as log:
        captured = io.StringIO()
        with contextlib.redirect_stdout(log), contextlib.redirect_stderr(captured):
            try:
                module.main(seed_command(launcher, flags, seed, folder))
            except SystemExit as e:  # argparse's error: the message is on stderr.
                if e.code:
                    error = captured.getvalue().strip().splitlines()[-1] if captured.getvalue() else str(e)
            except Exception:  # pylint: disable=broad-except
                error = traceback.format_exc()
        log.write(captured.getvalue())
    return dict(seed=seed, seconds=time.perf_counter() - start, error=error)


@dataclasses.dataclass
class SweepResult:
    """What a sweep did: which seeds ran, were already finished, or failed; `OUT/sweep.json`."""
    launcher: str
    flags: List[str]
    seeds: List[int]
    already_finished: List[int]
    ran: List[int]
    failed: Dict[int, str]
    wall_seconds: float

    @property
    def finished(self) -> List[int]:
        return sorted(self.already_finished + self.ran)

    def to_dict(self):
        return dataclasses.asdict(self)


def run_sweep(launcher: str, flags: Sequence[str], seeds: Sequence[int], out: str, cpus_per_seed: int = 1,
              address: Optional[str] = None, progress: bool = True) -> SweepResult:
    """Runs `launcher FLAGS` for every seed not yet finished in `out`, as Ray tasks.

    Raises:
      ValueError: an unknown launcher, a flag the sweep sets, no seeds, or `cpus_per_seed` below 1.
    """
    check_flags(launcher, flags)
    seeds = sorted(set(seeds))
    if not seeds:
        raise ValueError('a sweep needs at least one seed')
    if cpus_per_seed < 1:
        raise ValueError(f'`cpus_per_seed` must be 1 or more, got {cpus_per_seed!r}')
    flags = list(flags)
    if launcher == 'train_concept' and not any(f.split('=')[0] == '--workers' for f in flags):
        # Each seed steps its environments with the CPUs its task holds: in-process for one.
        flags += ['--workers', str(cpus_per_seed if cpus_per_seed > 1 else 0)]
    out = os.path.abspath(out)
    os.makedirs(out, exist_ok=True)
    start = time.perf_counter()
    done = [s for s in seeds if is_finished(seed_folder(out, s))]
    todo = [s for s in seeds if s not in done]
    failed = {}
    if todo:
        ray = ray_runtime.connect(address)
        remote = ray.remote(num_cpus=cpus_per_seed, max_retries=0)(run_seed)
        pending = [remote.remote(launcher, flags, s, seed_folder(out, s), os.getcwd()) for s in todo]
        if progress:
            print(f'{launcher}: {len(todo)} seed(s) to run ({todo}), {len(done)} finished already')
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            ended = ray.get(ready[0])
            if ended['error']:
                failed[ended['seed']] = ended['error']
            if progress:
                state = 'failed: ' + ended['error'].strip().splitlines()[-1] if ended['error'] else 'finished'
                print(f'seed {ended["seed"]} {state} after {ended["seconds"]:.0f} s; {len(pending)} running or queued')
    result = SweepResult(launcher=launcher, flags=flags, seeds=seeds, already_finished=done,
                         ran=[s for s in todo if s not in failed], failed=failed,
                         wall_seconds=time.perf_counter() - start)
    runs.write_json_atomically(os.path.join(out, SUMMARY_FILE), result.to_dict())
    return result
