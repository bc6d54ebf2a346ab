"""The report of a from-scratch pipeline run: `DIR/report.md`, its figures, a recording and a video.

It reads what the stages wrote (each run's `progress.json`, the evaluations' JSON, `pipeline.json`),
so it can be written again at any time from a finished run.
"""

import os

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top

from cnrl_suite import hierarchy  # pylint: disable=g-import-not-at-top
from cnrl_suite import seeding
from cnrl_suite import timeline
from cnrl_suite import video
from cnrl_suite.training import runs

# The paper's figures beside each stage (its concepts trained on 16 workers; it gives no wall times).
PAPER = {'orient': '2-3 M samples', 'lift': 'over 7.5 M samples', 'stack': '2-3 M samples',
         'stack_handoffs': '', 'stack_fine_tune': '', 'lift_clone': '', 'lift_in_network': '',
         'lift_centring': '', 'grasp_selector': 'not given',
         'root_selector': 'within 22,000 transitions',
         'evaluation': '500 of 500 episodes', 'report': ''}
CONCEPT_STAGES = ('orient', 'lift', 'stack')
SELECTOR_STAGES = ('grasp_selector', 'root_selector')


def _evaluations(pipeline, stage):
    """The training evaluations of `stage`'s run: the kept attempt's, for a control concept."""
    run = pipeline.state['stages'].get(stage, {}).get('run', os.path.join('runs', stage))
    return runs.read_json(pipeline.path(run, runs.PROGRESS_FILE))['evaluations']


def _samples(record) -> int:
    """A stage's TRPO samples, every attempt's for a control concept."""
    return sum(a['env_steps'] for a in record['attempts']) if 'attempts' in record else record['env_steps']


def _plot(pipeline, stages, path, xlabel, title):
    figure, axis = plt.subplots(figsize=(7, 4))
    for stage in stages:
        rows = _evaluations(pipeline, stage)
        axis.plot([r['env_steps'] for r in rows], [r['success_rate'] for r in rows], marker='.', label=stage)
    axis.axhline(runs.SUCCESS_TARGET, color='grey', linestyle='--', linewidth=1, label='95%')
    axis.set(xlabel=xlabel, ylabel='evaluation success rate', title=title, ylim=(-0.02, 1.02))
    axis.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


def _record_episode(pipeline):
    seed = seeding.derive(pipeline.seed, 'recording')
    loop = hierarchy.loop_at_episode(pipeline.network(), seed)
    frames = video.EpisodeVideo(loop.environment)
    (summary,) = timeline.record_loop(loop, pipeline.path('episode.rrd'), camera='front', loggers=[frames],
                                      recording_name=f'reproduce-seed{pipeline.seed}')
    frames.save(pipeline.path('episode.mp4'))
    return seed, summary


def _count(value):
    return 'none' if value is None else f'{value:,}'


def _stage_rows(state):
    rows = ['| stage | samples or transitions | first evaluation at 95% | success | wall time | paper |',
            '|---|---|---|---|---|---|']
    for stage, record in state['stages'].items():
        if stage in CONCEPT_STAGES:
            tries = len(record.get('attempts', ()))
            also = (f' (attempt {record["attempt"]} of {tries}; {_samples(record):,} in all)' if tries > 1 else '')
            done = (f'{_count(record["env_steps"])} samples{also}', _count(record['env_steps_to_95']),
                    f'{100 * record["shipped_success_rate"]:.0f}% of {record["shipped_episodes"]} in its task')
        elif stage in SELECTOR_STAGES:
            done = (f'{_count(record["env_steps"])} transitions', _count(record['env_steps_to_95']),
                    f'{100 * record["final_success_rate"]:.0f}% at its last evaluation')
        elif stage == 'stack_fine_tune':
            kept = 'kept' if record['kept'] else 'not kept'
            done = (f'{_count(record["env_steps"])} samples on', _count(record['env_steps_to_95']),
                    f'{100 * record["shipped_success_rate"]:.0f}% of {record["shipped_episodes"]} in its task, '
                    f'{100 * record["shipped_success_rate_before"]:.0f}% before ({kept})')
        elif stage == 'lift_clone':
            done = (f'{record["demonstrations"]:,} scripted episodes of {record["episodes"]:,}', '',
                    f'{round(record["success_rate"] * record["eval_episodes"])} of {record["eval_episodes"]} hand-offs')
        elif stage in ('lift_in_network', 'lift_centring'):
            kept = 'kept' if record['kept'] else 'not kept'
            done = (f'{_count(record["env_steps"])} samples', '',
                    f'network {record["network_before"]:,} to {record["network_after"]:,} of '
                    f'{record["network_episodes"]:,} at seed {record["network_seed"]} ({kept})')
        elif stage == 'stack_handoffs':
            done = (f'{record["episodes"]:,} network episodes', '',
                    f'{record["starts"]:,} Stack starts recorded')
        elif stage == 'evaluation':
            masks, plain = record['with_masks'], record['without_masks']
            done = (f'{masks["episodes"]} + {plain["episodes"]} episodes', '',
                    f'{masks["successes"]} with masks, {plain["successes"]} without')
        else:
            continue
        rows.append(f'| {stage} | {done[0]} | {done[1]} | {done[2]} | {record["wall_seconds"]:.0f} s | '
                    f'{PAPER[stage]} |')
    return rows


def _failures(pipeline, name):
    evaluated = runs.read_json(pipeline.path(f'evaluation_{name}.json'))
    lines = [f'{evaluated["successes"]} of {evaluated["episodes"]} succeeded; failures by cause '
             f'{evaluated["failure_causes"] or "none"}.']
    for failed in evaluated['failed_episodes']:
        lines.append(f'- episode {failed["episode"]}: {failed["cause"]}. Activations ended: '
                     f'{_activations(failed["ended"])}.')
    return lines


def _activations(ended) -> str:
    """Each ended activation in words, runs of identical ones counted once ("... x12")."""
    words = [f'{c} {how} after {steps}' + (f' ({detail})' if detail else '') for c, how, steps, detail in ended]
    runs_of = []
    for word in words:
        if runs_of and runs_of[-1][0] == word:
            runs_of[-1][1] += 1
        else:
            runs_of.append([word, 1])
    return '; '.join(word + (f' x{count}' if count > 1 else '') for word, count in runs_of)


def write(pipeline) -> dict:
    """Writes the report into the pipeline's folder; returns what it wrote."""
    state = pipeline.state
    _plot(pipeline, CONCEPT_STAGES, pipeline.path('concepts.png'), 'TRPO samples',
          'Control concepts: training evaluations')
    _plot(pipeline, SELECTOR_STAGES, pipeline.path('selectors.png'), 'training transitions',
          'Selectors: training evaluations')
    seed, summary = _record_episode(pipeline)
    machine = state['machine']
    stages = state['stages']
    samples = sum(_samples(stages[s])
                  for s in CONCEPT_STAGES + ('stack_fine_tune', 'lift_in_network', 'lift_centring'))
    transitions = sum(stages[s]['env_steps'] for s in SELECTOR_STAGES)
    command = (f'python -m launch.reproduce --out {pipeline.out_dir} --seed {pipeline.seed}'
               + (f' --workers {pipeline.workers}' if pipeline.workers is not None else '')
               + (' --smoke' if pipeline.budget.name == 'smoke' else ''))
    evaluation_seed = stages['evaluation']['seed']
    lines = [
        f'# The concept network from scratch, seed {pipeline.seed}', '',
        f'`{command}`', '',
        f'Machine: {machine["cpu"]}, {machine["cores"]} cores; `grasp_and_stack` raw MuJoCo ceiling '
        f'{machine["grasp_and_stack_ceiling"]:,} steps/s, the environment {machine["grasp_and_stack_steps_per_second"]:,} '
        f'steps/s (`launch.bench_env`\'s measure, medians of {pipeline.budget.bench_rounds} rounds of '
        f'{pipeline.budget.bench_steps} steps, before the first stage).', '',
        f'Stage wall time before this report: {pipeline.wall_seconds() / 60:.1f} min; {samples:,} TRPO samples and '
        f'{transitions:,} selector transitions.', '',
        *_stage_rows(state), '',
        '![control concepts](concepts.png)', '', '![selectors](selectors.png)', '',
        f'## The network on {stages["evaluation"]["with_masks"]["episodes"]} episodes (seed {evaluation_seed})', '',
        '### With masks (a deployed network)', '', *_failures(pipeline, 'with_masks'), '',
        '### Without masks (the paper\'s evaluation)', '', *_failures(pipeline, 'without_masks'), '',
        '## One episode', '',
        f'`episode.rrd` (`rerun episode.rrd`) and `episode.mp4`: episode 0 at seed {seed}, '
        f'{summary.outcome.value} in {summary.env_steps} steps.', '']
    with open(pipeline.path('report.md'), 'w') as f:
        f.write('\n'.join(lines))
    return dict(report=pipeline.path('report.md'), recording_seed=seed, recorded_outcome=summary.outcome.value)
