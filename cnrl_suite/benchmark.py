"""Each task's environment speed against the raw MuJoCo ceiling of the same model.

For each task it measures env steps/s with uniformly random actions, resets included at the episode
lengths the task's own terminals give; the mean reset time; the ratio of steps/s to the raw ceiling;
and the ratio to dm_control's `manipulation.load('stack_2_bricks_features')` with the same
random-action loop. The raw ceiling replays exactly the physics work the environment did: every
episode's start state and every step's actuator controls, recorded during the timed run, stepped with
bare `mujoco.mj_step(model, data, n_sub_steps)`; so it is mj_step's rate on the same model and the same
trajectories, divided by the physics steps per control step. Measurements alternate in rounds and
report medians, because a shared machine is noisy: only the ratios measured side by side in one run
mean much.

The environment's physics call is timed inside the loop too, which gives a bound: the ratio the
environment would reach if everything but that call and the resets took no time. A target above the
bound cannot be met by cutting the step's Python alone.
"""

import contextlib
import os
import statistics
import time

import mujoco
import numpy as np

import tasks


def random_action_loop(env, num_steps, random_state, record=False):
    """Times `num_steps` random-action steps, resets included.

    Returns (steps/s, resets, seconds in reset, trajectory), where the trajectory, when `record`, lists
    each episode's start (qpos, qvel) and the actuator controls of each of its steps.
    """
    spec = env.action_spec()
    actions = random_state.uniform(spec.minimum, spec.maximum, size=(num_steps,) + spec.shape)
    data = env.physics.data if record else None
    reset_seconds, resets, trajectory = 0.0, 0, []
    start = time.perf_counter()
    timestep = None
    for action in actions:
        if timestep is None or timestep.last():
            reset_start = time.perf_counter()
            timestep = env.reset()
            reset_seconds += time.perf_counter() - reset_start
            resets += 1
            if record:
                trajectory.append((data.qpos.copy(), data.qvel.copy(), []))
        timestep = env.step(action)
        if record:
            trajectory[-1][2].append(data.ctrl.copy())
    return num_steps / (time.perf_counter() - start), resets, reset_seconds, trajectory


def _raw_ceiling(env, trajectory):
    """Control steps/s of bare mj_step replaying the recorded starts and controls on `env`'s model."""
    model = env.physics.model.ptr
    data = mujoco.MjData(model)
    n_sub_steps = env.task.physics_steps_per_control_step
    num_steps = sum(len(controls) for _, _, controls in trajectory)
    start = time.perf_counter()
    for qpos, qvel, controls in trajectory:
        data.qpos[:], data.qvel[:] = qpos, qvel
        mujoco.mj_forward(model, data)
        for ctrl in controls:
            data.ctrl[:] = ctrl
            mujoco.mj_step(model, data, n_sub_steps)
    return num_steps / (time.perf_counter() - start)


@contextlib.contextmanager
def _timed_physics(env):
    """Times a `FastEnvironment`'s physics call while inside; yields a one-entry list of its seconds."""
    own = vars(env).get('_step_physics')  # An instance's own (a profiler's timer), else None.
    step_physics = env._step_physics  # pylint: disable=protected-access
    seconds = [0.0]

    def timed():
        start = time.perf_counter()
        step_physics()
        seconds[0] += time.perf_counter() - start

    env._step_physics = timed  # pylint: disable=protected-access
    try:
        yield seconds
    finally:
        if own is None:
            del env._step_physics  # The class's method again.
        else:
            env._step_physics = own


def _load_dm_control_stack():
    from dm_control import manipulation  # Imported here: it builds its task registry on import.
    return manipulation.load('stack_2_bricks_features', seed=0)


def _measure_round(envs, samples, reference, reference_rates, steps, random_state) -> None:
    """One round: each task's environment and its raw ceiling, then the dm_control reference."""
    for name, env in envs.items():
        with _timed_physics(env) as physics_seconds:
            rate, resets, reset_seconds, trajectory = random_action_loop(env, steps, random_state,
                                                                         record=True)
        raw = _raw_ceiling(env, trajectory)
        samples[name]['env'].append(rate)
        samples[name]['raw'].append(raw)
        samples[name]['reset_ms'].append(1e3 * reset_seconds / resets)
        samples[name]['episode_steps'].append(steps / resets)
        # The ratio the environment would reach if all but its physics call and its resets took no
        # time: the ceiling's seconds over those two's, for the same steps.
        samples[name]['physics_us'].append(1e6 * physics_seconds[0] / steps)
        samples[name]['bound'].append((steps / raw) / (physics_seconds[0] + reset_seconds))
    if reference is not None:
        reference_rates.append(random_action_loop(reference, steps // 3, random_state)[0])


def benchmark_tasks(names=tasks.TASKS, steps: int = 3000, rounds: int = 3,
                    dm_control_reference: bool = True) -> dict:
    """{'tasks': {name: figures}, 'dm_control_stack_steps_per_second': rate or None}, each figure the
    median over `rounds` alternating rounds of `steps` control steps."""
    for name in names:
        if name not in tasks.TASKS:
            raise ValueError(f'unknown task {name!r}; valid tasks are {", ".join(tasks.TASKS)}')
    if steps <= 0 or rounds <= 0:
        raise ValueError(f'`steps` and `rounds` must be positive, got {steps} and {rounds}')
    random_state = np.random.RandomState(0)
    envs = {name: tasks.load(name, seed=0) for name in names}
    reference = _load_dm_control_stack() if dm_control_reference else None
    samples = {name: {'env': [], 'raw': [], 'reset_ms': [], 'episode_steps': [], 'physics_us': [], 'bound': []}
               for name in names}
    reference_rates = []
    for _ in range(rounds):
        _measure_round(envs, samples, reference, reference_rates, steps, random_state)
    reference_rate = statistics.median(reference_rates) if reference_rates else None
    results = {}
    for name in names:
        s = samples[name]
        row = dict(steps_per_second=statistics.median(s['env']), ceiling=statistics.median(s['raw']),
                   ratio_to_ceiling=statistics.median([e / r for e, r in zip(s['env'], s['raw'])]),
                   reset_ms=statistics.median(s['reset_ms']),
                   mean_episode_steps=statistics.median(s['episode_steps']),
                   physics_us_in_loop=statistics.median(s['physics_us']),
                   ceiling_us=1e6 / statistics.median(s['raw']),
                   ratio_without_step_python=statistics.median(s['bound']),
                   start_redraws=envs[name].start_redraws)
        if reference_rate:
            row['ratio_to_dm_control_stack'] = row['steps_per_second'] / reference_rate
        results[name] = row
    return {'tasks': results, 'dm_control_stack_steps_per_second': reference_rate,
            'cpu_count': os.cpu_count(), 'rounds': rounds, 'steps': steps}


def format_table(benchmark: dict) -> str:
    """`benchmark_tasks`' figures as the table `launch.bench_env` prints."""
    reference_rate = benchmark['dm_control_stack_steps_per_second']
    lines = [f'{"task":>16} {"steps/s":>9} {"ceiling":>9} {"ratio":>6} {"reset ms":>9} {"ep steps":>9}'
             f' {"vs dm_control":>14}']
    for name, row in benchmark['tasks'].items():
        versus = f'{row["ratio_to_dm_control_stack"]:.2f}x' if reference_rate else '-'
        lines.append(f'{name:>16} {row["steps_per_second"]:9.0f} {row["ceiling"]:9.0f} '
                     f'{row["ratio_to_ceiling"]:6.2f} {row["reset_ms"]:9.2f} {row["mean_episode_steps"]:9.1f} '
                     f'{versus:>14}')
    if reference_rate:
        lines.append(f'dm_control stack_2_bricks_features: {reference_rate:.0f} steps/s (random actions, '
                     'resets included)')
    lines.append(f'{"us per step":>16} {"ceiling":>9} {"physics":>9} {"resets":>9} {"the rest":>9} '
                 f'{"bound":>6}   (bound: the ratio with all but the physics call and resets free)')
    for name, row in benchmark['tasks'].items():
        step_us = 1e6 / row['steps_per_second']
        reset_us = 1e3 * row['reset_ms'] / row['mean_episode_steps']
        rest_us = step_us - row['physics_us_in_loop'] - reset_us
        lines.append(f'{name:>16} {row["ceiling_us"]:9.1f} {row["physics_us_in_loop"]:9.1f} {reset_us:9.1f} '
                     f'{rest_us:9.1f} {row["ratio_without_step_python"]:6.2f}')
    redraws = ', '.join(f'{name} {row["start_redraws"]}' for name, row in benchmark['tasks'].items())
    lines.append(f'start states drawn again where their IK missed: {redraws}')
    lines.append(f'cpu: {benchmark["cpu_count"]} cores; {benchmark["rounds"]} rounds of {benchmark["steps"]} '
                 'steps, medians')
    return '\n'.join(lines)
