"""What recording costs: a network's loop alone, and with a rerun timeline, a camera and a video.

Each configuration runs the same episodes (the loop is rebuilt at the same seed), in alternating rounds,
and reports the median wall time per environment step, so that the ratios to the loop alone, measured
side by side in one run, say what each recording adds.
"""

import os
import statistics
import tempfile
import time

from cnrl_suite import hierarchy
from cnrl_suite import timeline
from cnrl_suite import video

CONFIGURATIONS = ('loop alone', 'timeline', 'timeline + front camera', 'video',
                  'timeline + front camera + video')


def _run(network, seed: int, episodes: int, configuration: str, folder: str) -> float:
    """Seconds per environment step of `episodes` episodes of `network` recorded as `configuration`."""
    loop = hierarchy.loop_at_episode(network, seed)
    frames = [video.EpisodeVideo(loop.environment)] if 'video' in configuration else []
    start = time.perf_counter()
    if configuration.startswith('timeline'):
        camera = 'front' if 'camera' in configuration else None
        summaries = timeline.record_loop(loop, os.path.join(folder, 'episodes.rrd'), episodes, camera=camera,
                                         loggers=frames)
    else:
        loop.logger = hierarchy.Loggers(frames)
        summaries = [loop.run_episode() for _ in range(episodes)]
    return (time.perf_counter() - start) / sum(s.env_steps for s in summaries)


def measure(network, seed: int = 0, episodes: int = 3, rounds: int = 3) -> dict:
    """{configuration: {'ms_per_step', 'ratio'}}: medians over `rounds`, ratios to the loop alone."""
    samples = {c: [] for c in CONFIGURATIONS}
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(rounds):
            for configuration in CONFIGURATIONS:
                samples[configuration].append(_run(network, seed, episodes, configuration, folder))
    medians = {c: statistics.median(s) for c, s in samples.items()}
    base = medians['loop alone']
    return {c: dict(ms_per_step=1000 * m, ratio=m / base) for c, m in medians.items()}


def format_table(figures: dict) -> str:
    lines = [f'{"configuration":>32}  ms/step  x loop alone']
    lines += [f'{c:>32}  {f["ms_per_step"]:7.2f}  {f["ratio"]:12.2f}' for c, f in figures.items()]
    return '\n'.join(lines)
