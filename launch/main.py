"""The main job: train the two-level network's selectors, evaluate, record an episode, benchmark, render.

  python -m launch.main [--out outputs] [--concepts scripted|learned] [--max-env-steps N]

On a fresh 2-core machine this takes a few minutes. As the paper did, it trains each selector after its
children, with DQN over frozen children (the paper's no-op variant for children chosen outside their
validity region, and evaluations without masks): first the multilevel network's Grasp selector over
Orient and Lift, until its first evaluation at 95% success, then the root over Staging-1, that Grasp,
Staging-2 and Stack. It evaluates the trained network on 100 randomized episodes (masking such
children, as a deployed network does), records one episode as a rerun timeline and a video in one run,
benchmarks every task against the raw MuJoCo ceiling and renders each task's start state; then it says
where each output is.
Concepts default to the learned ones shipped in `assets/weights/` (the scripted ones if any of Orient,
Lift and Stack is missing there).
"""

import argparse
import dataclasses
import os

from cnrl_suite import benchmark
from cnrl_suite import evaluation
from cnrl_suite import hierarchy
from cnrl_suite import learned
from cnrl_suite import library
from cnrl_suite import recipes
from cnrl_suite import rendering
from cnrl_suite import seeding
from cnrl_suite import timeline
from cnrl_suite import training
from cnrl_suite import video
from cnrl_suite.training import runs
from launch import common

EVALUATION_EPISODES = 100


def _default_concepts() -> str:
    shipped = all(os.path.exists(os.path.join(learned.WEIGHTS_DIR, f'{n}.npz'))
                  for n in learned.CONTROL_CONCEPTS)
    return 'learned' if shipped else 'scripted'


def _describe(name: str, result) -> None:
    print(f'  {name}: env_steps_to_95={result.env_steps_to_95} decisions_to_95={result.decisions_to_95} '
          f'final_success_rate={result.final_success_rate:.2f} env_steps={result.env_steps}')


def _train_selectors(args, concepts, out):
    """Grasp until its first evaluation at 95%, then the root over it; returns both results."""
    base = training.SelectorTrainingConfig(network='multilevel', concepts=concepts,
                                           max_env_steps=args.max_env_steps)
    print(f'1/6 training the Grasp selector over {concepts} Orient and Lift (until 95% success, at most '
          f'{args.max_env_steps} transitions)')
    grasp_config = dataclasses.replace(base, selector=library.GRASP, stop_at_target=True)
    grasp = training.train_selector(grasp_config, recipes.GRASP.dqn, os.path.join(out, 'grasp_selector'), args.seed,
                                    progress_bar=True)
    _describe('Grasp', grasp)
    print(f'2/6 training the root selector over it ({args.max_env_steps} transitions)')
    root_config = dataclasses.replace(base, grasp_checkpoint=grasp.checkpoint)
    root = training.train_selector(root_config, recipes.ROOT.dqn, os.path.join(out, 'selector'), args.seed,
                                   progress_bar=True)
    _describe('root', root)
    return grasp, root


def _evaluate(args, concepts, out, checkpoints, policies) -> str:
    """The trained network on episodes no training drew; returns the evaluation's JSON path."""
    evaluation_seed = seeding.derive(args.seed, 'evaluation')
    print(f'3/6 evaluating the trained network on {EVALUATION_EPISODES} episodes (`launch.evaluate --seed '
          f'{evaluation_seed}` with these checkpoints repeats it)')
    network = library.build('multilevel', concepts, invalid_child='mask', **policies)
    measured = evaluation.evaluate_network(network, EVALUATION_EPISODES, evaluation_seed)
    print(measured.report())
    path = os.path.join(out, 'evaluation.json')
    common.write_json(path, dict(network='multilevel', concepts=concepts, invalid_child='mask',
                                 regions='deployment', **measured.to_dict(),
                                 **evaluation.policy_summary('multilevel', concepts, checkpoints)))
    return path


def _record(args, concepts, out, policies):
    """One more episode, as a rerun timeline (with the front camera) and as a video; returns their paths."""
    seed = seeding.derive(args.seed, 'recording')
    print(f'4/6 recording one episode (seed {seed}) as a rerun timeline and a video')
    recording, episode_video = os.path.join(out, 'episode.rrd'), os.path.join(out, 'episode.mp4')
    loop = hierarchy.loop_at_episode(library.build('multilevel', concepts, **policies), seed)
    frames = video.EpisodeVideo(loop.environment)
    timeline.record_loop(loop, recording, recording_name=f'multilevel-{concepts}-seed{seed}', camera='front',
                         loggers=[frames])
    frames.save(episode_video)
    return recording, episode_video


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', type=common.output_folder, default='outputs')
    parser.add_argument('--concepts', choices=('scripted', 'learned', 'mixed'), default=None)
    parser.add_argument('--max-env-steps', type=common.count, default=runs.SELECTOR_BUDGET)
    parser.add_argument('--seed', type=common.seed, default=0)
    parser.add_argument('--bench-steps', type=common.count, default=3000)
    args = parser.parse_args(argv)
    concepts, out = args.concepts or _default_concepts(), args.out
    grasp, root = _train_selectors(args, concepts, out)
    checkpoints = {library.ROOT: root.checkpoint, library.GRASP: grasp.checkpoint}
    policies = learned.dqn_selector_policies(checkpoints, 'multilevel', concepts)
    evaluation_json = _evaluate(args, concepts, out, checkpoints, policies)
    recording, episode_video = _record(args, concepts, out, policies)
    print('5/6 benchmarking the environments')
    bench_json = os.path.join(out, 'bench_env.json')
    figures = benchmark.benchmark_tasks(steps=args.bench_steps)
    print(benchmark.format_table(figures))
    common.write_json(bench_json, figures)
    print('6/6 rendering start frames')
    frames = rendering.render_start_frames(os.path.join(out, 'frames'))
    print('\noutputs:')
    print(f'  learning curves:  {os.path.join(out, "selector", "learning_curve.png")} (root), '
          f'{os.path.join(out, "grasp_selector", "learning_curve.png")} (Grasp)')
    print(f'  training results: {os.path.join(out, "selector", "result.json")}, '
          f'{os.path.join(out, "grasp_selector", "result.json")}')
    print(f'  evaluation:       {evaluation_json}')
    print(f'  rerun recording:  {recording}  (open with `rerun {recording}`)')
    print(f'  video:            {episode_video}')
    print(f'  benchmark:        {bench_json}')
    print(f'  rendered frames:  {os.path.dirname(frames[0])}/')

if __name__ == '__main__':
    main()
