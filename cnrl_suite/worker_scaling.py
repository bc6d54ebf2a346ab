"""How TRPO's throughput grows with rollout workers, measured in parts and simulated past this machine.

Synchronous TRPO alternates collection and learning: a batch of B steps shared by W workers costs

    wall(W, B) = (B / W) * step + W * call + learn(B)

where `step` is one environment and policy step on one worker, `call` the driver's cost of sending one
worker its parameters and taking back its segment, and `learn(B)` one policy and value update. Each part
is measured here on the real task and learner. `simulate` then runs the real TRPO agent with stand-in
workers: threads that sleep for their share of steps at the measured step time and return slices of a
recorded batch, the driver paying the measured `call` for each, so that 16, 64 or 256 workers can be
tried on two cores. `backend_throughput` compares Ray actors with local processes on the real task,
and both with the task's own rate: uniformly random actions stepped in as many processes, resets
included, which is what collection would cost with a free policy and a free learner.
"""

import functools
import multiprocessing
import pickle
import statistics
import time
from concurrent import futures
from typing import Dict, List, Sequence

import numpy as np

from agents import ray_runtime
from agents.trpo import agent as trpo_agent
from agents.trpo import config as trpo_config
from agents.trpo import workers as workers_lib
from cnrl_suite import benchmark
from cnrl_suite.training import concept as concept_training


def _factory(concept: str):
    return functools.partial(concept_training.training_environment, concept, {}, 0.0)


def _timed_updates(agent, updates: int) -> Dict[str, float]:
    """Seconds over `updates` updates (after one untimed: compiling, building environments), and parts."""
    agent.update()
    start = time.perf_counter()
    parts = dict(collect_seconds=0.0, learner_seconds=0.0, environment_seconds=0.0, actor_seconds=0.0)
    for _ in range(updates):
        metrics = agent.update()
        for name in parts:
            parts[name] += metrics[name]
    parts['step_seconds'] = parts['environment_seconds'] + parts['actor_seconds']
    seconds = time.perf_counter() - start
    steps = updates * agent.config.timesteps_per_batch
    return dict(samples_per_second=steps / seconds, learner_share=parts['learner_seconds'] / seconds,
                # A step's microseconds in the environment (step and resets) and in the actor, on its worker.
                environment_us_per_step=1e6 * parts['environment_seconds'] / steps,
                actor_us_per_step=1e6 * parts['actor_seconds'] / steps,
                # The collection's time beyond its workers' mean stepping, per update: pipes or Ray, and
                # waiting for the worker that stepped longest.
                transfer_seconds_per_update=(parts['collect_seconds'] - parts['step_seconds'] / agent.workers.num_processes)
                / updates)


def _random_steps_seconds(concept: str, steps: int, seed: int) -> float:
    """Seconds for `steps` uniformly random actions in `concept`'s training task, resets included (the
    environment built and reset once before the clock starts)."""
    environment = _factory(concept)(seed=seed)
    try:
        environment.reset()
        rate, _, _, _ = benchmark.random_action_loop(environment, steps, np.random.RandomState(seed))
        return steps / rate
    finally:
        environment.close()


def random_action_rate(pool: futures.Executor, concept: str, workers: int, steps: int) -> float:
    """Environment steps/s of `workers` processes of `pool` each stepping `steps` random actions at
    once: the total over the slowest one's seconds."""
    seconds = list(pool.map(_random_steps_seconds, [concept] * workers, [steps] * workers, range(workers)))
    return workers * steps / max(seconds)


def backend_throughput(concept: str = 'lift', workers: int = 2, updates: int = 10, rounds: int = 3,
                       ray_address=None, batch: int = 1024) -> dict:
    """TRPO samples/s with `workers` Ray actors against as many local processes, in alternating rounds
    of `updates` updates of `batch` steps each on `concept`'s task (same seed: the same batches), and
    the task's random-action steps/s in as many processes (`updates * batch` steps in all) in each round
    beside them; the medians, their ratios and each round's ratios."""
    ray_runtime.connect(ray_address)
    measured = {'local': [], 'ray': []}
    random_rates = []
    with futures.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context('spawn')) as pool:
        for _ in range(rounds):
            for backend in ('local', 'ray'):
                with trpo_agent.TRPO(_factory(concept), trpo_config.TRPOConfig(timesteps_per_batch=batch), seed=0,
                                     num_workers=workers, backend=backend) as agent:
                    measured[backend].append(_timed_updates(agent, updates))
            random_rates.append(random_action_rate(pool, concept, workers, max(1, updates * batch // workers)))
    median = {b: {k: statistics.median(r[k] for r in rs) for k in rs[0]} for b, rs in measured.items()}
    random_rate = statistics.median(random_rates)
    return dict(concept=concept, workers=workers, batch=batch, updates=updates, rounds=rounds,
                rounds_measured=measured, median=median,
                ray_to_local=median['ray']['samples_per_second'] / median['local']['samples_per_second'],
                round_ratios=[r['samples_per_second'] / l['samples_per_second']
                              for r, l in zip(measured['ray'], measured['local'])],
                random_action_rates=random_rates, random_action_rate=random_rate,
                local_to_random=median['local']['samples_per_second'] / random_rate,
                local_to_random_rounds=[l['samples_per_second'] / r
                                        for l, r in zip(measured['local'], random_rates)])


def lockstep_throughput(concept: str = 'orient', workers: int = 2, envs_per_worker: int = 4, updates: int = 10,
                        rounds: int = 3, batch: int = 1024) -> dict:
    """TRPO samples/s with `workers` local processes of one environment each against as many processes of
    `envs_per_worker` environments in lockstep (one policy forward pass a step for all of a worker's,
    `agents.trpo.vector_rollout`), in alternating rounds of `updates` updates of `batch` steps on
    `concept`'s task, and the task's random-action steps/s in as many processes in each round beside
    them; the medians, their ratios and each round's ratios."""
    kinds = (1, envs_per_worker)
    measured = {k: [] for k in kinds}
    random_rates = []
    with futures.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context('spawn')) as pool:
        for _ in range(rounds):
            for k in kinds:
                config = trpo_config.TRPOConfig(timesteps_per_batch=batch, envs_per_worker=k)
                with trpo_agent.TRPO(_factory(concept), config, seed=0, num_workers=workers) as agent:
                    measured[k].append(_timed_updates(agent, updates))
            random_rates.append(random_action_rate(pool, concept, workers, max(1, updates * batch // workers)))
    rate = lambda k: [m['samples_per_second'] for m in measured[k]]
    median = {k: statistics.median(rate(k)) for k in kinds}
    per_step = {str(k): {name: statistics.median(m[name] for m in measured[k])
                         for name in ('environment_us_per_step', 'actor_us_per_step')} for k in kinds}
    random_rate = statistics.median(random_rates)
    return dict(concept=concept, workers=workers, envs_per_worker=envs_per_worker, batch=batch, updates=updates,
                rounds=rounds, rounds_measured={str(k): measured[k] for k in kinds},
                samples_per_second={str(k): median[k] for k in kinds}, per_step=per_step,
                random_action_rates=random_rates, random_action_rate=random_rate,
                lockstep_to_single=median[envs_per_worker] / median[1],
                lockstep_to_single_rounds=[a / b for a, b in zip(rate(envs_per_worker), rate(1))],
                to_random={str(k): median[k] / random_rate for k in kinds},
                to_random_rounds={str(k): [a / r for a, r in zip(rate(k), random_rates)] for k in kinds})


def format_lockstep(result: dict) -> str:
    k = result['envs_per_worker']
    lines = [f'TRPO on {result["concept"]}, {result["workers"]} worker processes, {result["updates"]} updates of '
             f'{result["batch"]} steps x {result["rounds"]} alternating rounds (medians):']
    for kind in ('1', str(k)):
        each = ', '.join(f'{r:.2f}' for r in result['to_random_rounds'][kind])
        lines.append(f'  {kind:>2} environment(s) per worker {result["samples_per_second"][kind]:7.0f} samples/s, '
                     f'{result["to_random"][kind]:.3f} of random actions (each round: {each}); a step on its '
                     f'worker: environment {result["per_step"][kind]["environment_us_per_step"]:.0f} us, '
                     f'actor {result["per_step"][kind]["actor_us_per_step"]:.0f} us')
    lines.append(f'  random actions in {result["workers"]} processes {result["random_action_rate"]:7.0f} steps/s')
    lines.append(f'  {k} per worker / 1 per worker: {result["lockstep_to_single"]:.3f} (each round: '
                 + ', '.join(f'{r:.2f}' for r in result['lockstep_to_single_rounds']) + ')')
    return '\n'.join(lines)


_PER_STEP = ('observations', 'actions', 'rewards', 'discounts', 'next_observations', 'ends', 'truncations',
             'terminations', 'steps')


def rows(batch: workers_lib.Batch, indices) -> workers_lib.Batch:
    """The steps `indices` of `batch`, without its finished episodes (a segment to send back)."""
    return batch._replace(**{name: getattr(batch, name)[indices] for name in _PER_STEP},
                          episode_returns=batch.episode_returns[:0], episode_lengths=batch.episode_lengths[:0])


class StandInWorkers(workers_lib.RolloutWorkers):
    """`num_workers` threads standing in for remote workers: each sleeps its share of steps at
    `step_seconds` a step and returns the next slice of a recorded batch; the driver serializes the
    parameters once, deserializes every segment (the work a Ray driver does) and pays `call_seconds`
    per worker."""

    def __init__(self, recorded: workers_lib.Batch, num_workers: int, step_seconds: float, call_seconds: float):
        self._recorded, self._step, self._call = recorded, step_seconds, call_seconds
        self._pool = futures.ThreadPoolExecutor(num_workers)
        self._num_workers = num_workers
        self._cursor = 0

    @property
    def num_workers(self) -> int:
        return self._num_workers

    def _segment(self, shared_variables: bytes, first: int, share: int) -> bytes:
        pickle.loads(shared_variables)
        start = time.perf_counter()
        time.sleep(share * self._step)
        segment = rows(self._recorded, np.arange(first, first + share) % len(self._recorded.rewards))
        segment = segment._replace(environment_seconds=time.perf_counter() - start, actor_seconds=0.0)
        segment.ends[-1] = True
        return pickle.dumps(segment, protocol=5)

    def collect(self, policy_params, normalizer, num_steps):
        shares = workers_lib.split_steps(num_steps, self._num_workers)
        shared = pickle.dumps((policy_params, normalizer), protocol=5)
        pending = []
        for share in shares:  # The driver sends one worker after another: half a call's cost each,
            time.sleep(self._call / 2)
            pending.append(self._pool.submit(self._segment, shared, self._cursor, share))
            self._cursor += share
        segments = []
        for segment in pending:  # and takes their segments back one after another.
            segments.append(pickle.loads(segment.result()))
            time.sleep(self._call / 2)
        return workers_lib.concatenate(segments)

    def state(self):
        return []

    def restore(self, states):
        del states

    def close(self):
        self._pool.shutdown()


def measure_parts(concept: str = 'lift', batch_sizes: Sequence[int] = (256, 1024, 4096, 16384),
                  calls: int = 200, ray_address=None) -> dict:
    """The step time on one worker, the learner's update time at each batch size, the bytes sent and
    returned per update, and the Ray driver's cost per actor call (round trips to 2 actors, with the
    parameters and a 512-step segment)."""
    factory = _factory(concept)
    with trpo_agent.TRPO(factory, trpo_config.TRPOConfig(), seed=0, num_workers=0) as agent:
        params = agent.get_variables(['policy'])[0]
        variables = (params, agent.normalizer.params())
        recorded = agent.workers.collect(params, variables[1], max(batch_sizes))
    step_seconds = (recorded.environment_seconds + recorded.actor_seconds) / len(recorded.rewards)
    learner = {}
    for size in batch_sizes:
        workers = StandInWorkers(recorded, 1, 0.0, 0.0)
        with trpo_agent.TRPO(factory, trpo_config.TRPOConfig(timesteps_per_batch=size), seed=0,
                             workers=workers) as agent:
            agent.update()  # Compiles for this batch size.
            learner[size] = statistics.median(agent.update()['learner_seconds'] for _ in range(5))
    segment = rows(recorded, np.arange(min(512, len(recorded.rewards))))
    return dict(concept=concept, step_seconds=step_seconds, learner_seconds=learner,
                parameter_bytes=len(pickle.dumps(variables, protocol=5)),
                batch_bytes_per_step=len(pickle.dumps(segment, protocol=5)) / len(segment.rewards),
                ray_call_seconds=_ray_call_seconds(variables, segment, calls, ray_address))


class _Echo:
    """A stand-in Ray actor: takes the parameters, returns a fixed segment."""

    def __init__(self, segment):
        self._segment = segment

    def collect(self, variables, num_steps):
        del variables, num_steps
        return self._segment


def _ray_call_seconds(variables, segment, calls: int, ray_address) -> float:
    """The driver's seconds per actor call: parameters put once per round, 2 actors answering at once."""
    ray = ray_runtime.connect(ray_address)
    actors = [ray.remote(num_cpus=1)(_Echo).remote(segment) for _ in range(2)]
    ray.get([a.collect.remote(None, 0) for a in actors])
    start = time.perf_counter()
    for _ in range(calls // 2):
        shared = ray.put(variables)
        ray.get([a.collect.remote(shared, len(segment.rewards)) for a in actors])
    seconds = (time.perf_counter() - start) / (2 * (calls // 2))
    for actor in actors:
        ray.kill(actor)
    return seconds


def simulate(parts: dict, worker_counts: Sequence[int] = (1, 2, 4, 8, 16, 32, 64, 128, 256),
             batch_sizes: Sequence[int] = (1024, 4096, 16384), updates: int = 3) -> List[dict]:
    """The real TRPO agent on stand-in workers at the measured step and call times: samples/s and the
    learner's share of wall time for each worker count and batch size, beside the model's prediction."""
    factory = _factory(parts['concept'])
    with trpo_agent.TRPO(factory, trpo_config.TRPOConfig(), seed=0, num_workers=0) as agent:
        recorded = agent.workers.collect(agent.get_variables(['policy'])[0], agent.normalizer.params(),
                                         max(batch_sizes))
    rows = []
    for size in batch_sizes:
        for count in worker_counts:
            if count > size:
                continue
            workers = StandInWorkers(recorded, count, parts['step_seconds'], parts['ray_call_seconds'])
            with trpo_agent.TRPO(factory, trpo_config.TRPOConfig(timesteps_per_batch=size), seed=0,
                                 workers=workers) as agent:
                measured = _timed_updates(agent, updates)
            rows.append(dict(batch=size, workers=count, samples_per_second=measured['samples_per_second'],
                             learner_share=measured['learner_share'],
                             model_samples_per_second=model_samples_per_second(parts, count, size)))
    return rows


def model_samples_per_second(parts: dict, workers: int, batch: int, call_seconds=None) -> float:
    """The model's samples/s: B / ((B / W) * step + W * call + learn(B))."""
    call = parts['ray_call_seconds'] if call_seconds is None else call_seconds
    return batch / (batch / workers * parts['step_seconds'] + workers * call + parts['learner_seconds'][batch])


def model_limits(parts: dict, batch: int) -> dict:
    """Where the model says throughput stops growing at `batch`: the worker count of its peak,
    sqrt(B * step / call); the most workers for which collection still takes at least as long as the
    learner (the learner under half of wall time) at the measured call cost and with a free one,
    B * step / learn(B); and the learner's share at the peak."""
    step, call, learn = parts['step_seconds'], parts['ray_call_seconds'], parts['learner_seconds'][batch]
    peak = max(1, round((batch * step / call) ** 0.5)) if call > 0 else batch
    under_half = [w for w in range(1, batch + 1) if batch / w * step + w * call >= learn]
    return dict(batch=batch, peak_workers=peak,
                peak_samples_per_second=model_samples_per_second(parts, peak, batch),
                learner_share_at_peak=learn / (batch / peak * step + peak * call + learn),
                learner_under_half_up_to=max(under_half) if under_half else 0,
                learner_under_half_always=len(under_half) == batch,
                learner_under_half_up_to_free_calls=int(batch * step // learn))


def format_backends(result: dict) -> str:
    lines = [f'TRPO on {result["concept"]}, {result["workers"]} workers, {result["updates"]} updates of '
             f'{result["batch"]} steps x {result["rounds"]} alternating rounds (medians):']
    for backend in ('local', 'ray'):
        m = result['median'][backend]
        lines.append(f'  {backend:5s} {m["samples_per_second"]:7.0f} samples/s, learner {100 * m["learner_share"]:4.1f}% '
                     f'of wall time, transfer and wait {1000 * m["transfer_seconds_per_update"]:5.1f} ms per update')
    lines.append(f'  ray / local: {result["ray_to_local"]:.3f} (each round: '
                 + ', '.join(f'{r:.2f}' for r in result['round_ratios']) + ')')
    lines.append(f'  random actions in {result["workers"]} processes {result["random_action_rate"]:7.0f} steps/s; '
                 f'local TRPO / random: {result["local_to_random"]:.3f} (each round: '
                 + ', '.join(f'{r:.2f}' for r in result['local_to_random_rounds']) + ')')
    return '\n'.join(lines)


def format_parts(parts: dict) -> str:
    lines = [f'measured parts on {parts["concept"]}: step {1000 * parts["step_seconds"]:.3f} ms on one worker; '
             f'Ray call {1000 * parts["ray_call_seconds"]:.2f} ms per worker; parameters '
             f'{parts["parameter_bytes"] / 1024:.0f} KiB, batch {parts["batch_bytes_per_step"]:.0f} bytes per step',
             '  learner update: ' + ', '.join(f'batch {b}: {1000 * s:.0f} ms' for b, s in parts['learner_seconds'].items())]
    return '\n'.join(lines)


def format_limits(limits: dict) -> str:
    under = ('at every worker count' if limits['learner_under_half_always']
             else f'up to {limits["learner_under_half_up_to"]} workers')
    return (f'batch {limits["batch"]}: throughput peaks at {limits["peak_workers"]} workers '
            f'({limits["peak_samples_per_second"]:,.0f} samples/s, learner {100 * limits["learner_share_at_peak"]:.0f}% '
            f'of wall time); the learner stays under half {under}, and with free calls up to '
            f'{limits["learner_under_half_up_to_free_calls"]} workers')


def format_simulation(rows: List[dict]) -> str:
    lines = ['| batch | workers | samples/s | learner share | model samples/s |', '|---|---|---|---|---|']
    for row in rows:
        lines.append(f'| {row["batch"]} | {row["workers"]} | {row["samples_per_second"]:,.0f} | '
                     f'{100 * row["learner_share"]:.0f}% | {row["model_samples_per_second"]:,.0f} |')
    return '\n'.join(lines)
