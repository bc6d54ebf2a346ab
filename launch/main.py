"""The main job: train the two-level network's selectors, evaluate, record an episode, benchmark, render.

  python -m launch.main [--out outputs] [--concepts scripted|learned] [--max-env-steps N]

On a fresh 2-core machine this takes a few minutes. As the paper did, it trains each selector after its
children, with DQN over frozen children (the paper's no-op variant for children chosen outside their
validity region, and evaluations without masks): first the multilevel network's Grasp selector over
Orient and Lift, until its first evaluation at 95% success, then the root over Staging-1, that Grasp,
Staging-2 and Stack. It evaluates the trained network on 100
randomized episodes (masking such children, as a deployed network does), records one episode as a rerun
timeline, benchmarks every task against the raw MuJoCo ceiling and renders each task's start state;
then it says where each output is. Concepts default to the learned ones shipped in `assets/weights/`
(the scripted ones if any of Orient, Lift and Stack is missing there).
"""

import argparse
import os
import subprocess
import sys

os.environ.setdefault('MUJOCO_GL', 'egl')

from cnrl_suite import learned  # pylint: disable=g-import-not-at-top
from cnrl_suite import library  # pylint: disable=g-import-not-at-top
from launch import evaluate  # pylint: disable=g-import-not-at-top
from launch import record  # pylint: disable=g-import-not-at-top
from launch import render_frames  # pylint: disable=g-import-not-at-top
from launch import train_selector  # pylint: disable=g-import-not-at-top


# Grasp makes a few hundred decisions to its 95%, where DQN's paper settings (1,000 decisions before
# learning, exploration decayed over 10,000) would still be exploring: scaled to that budget.
GRASP_DQN_FLAGS = ('--dqn', 'learning_starts=100', '--dqn', 'epsilon_decay_steps=500',
                   '--dqn', 'target_update_period=100')
# The root: the same, and 4 gradient steps per decision (10 seeds of 10 at 95% within 22,000 transitions,
# mean 6,358, against 17,252 with the paper's settings; Grasp and root together 10 of 10, README).
ROOT_DQN_FLAGS = GRASP_DQN_FLAGS + ('--dqn', 'gradient_steps=4')


def _default_concepts():
    shipped = all(os.path.exists(os.path.join(learned.WEIGHTS_DIR, f'{n}.npz'))
                  for n in learned.CONTROL_CONCEPTS)
    return 'learned' if shipped else 'scripted'


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', default='outputs')
    parser.add_argument('--concepts', choices=('scripted', 'learned', 'mixed'), default=None)
    parser.add_argument('--max-env-steps', type=int, default=22_000)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--bench-steps', type=int, default=3000)
    args = parser.parse_args(argv)
    concepts = args.concepts or _default_concepts()
    out = args.out
    os.makedirs(out, exist_ok=True)
    grasp_dir, selector_dir = os.path.join(out, 'grasp_selector'), os.path.join(out, 'selector')
    common = ['--network', 'multilevel', '--concepts', concepts, '--max-env-steps', str(args.max_env_steps),
              '--seed', str(args.seed)]
    print(f'1/6 training the Grasp selector over {concepts} Orient and Lift (until 95% success, at most '
          f'{args.max_env_steps} transitions)')
    train_selector.main(common + ['--selector', library.GRASP, *GRASP_DQN_FLAGS, '--stop-at-target',
                                  '--out', grasp_dir])
    grasp_checkpoint = os.path.join(grasp_dir, 'dqn.npz')
    print(f'2/6 training the root selector over it ({args.max_env_steps} transitions)')
    train_selector.main(common + ['--grasp-checkpoint', grasp_checkpoint, *ROOT_DQN_FLAGS,
                                  '--out', selector_dir])
    print('3/6 evaluating the trained network on 100 episodes')
    evaluation_json = os.path.join(out, 'evaluation.json')
    checkpoint = os.path.join(selector_dir, 'dqn.npz')
    evaluate.main(['--network', 'multilevel', '--concepts', concepts, '--invalid-child', 'mask',
                   '--episodes', '100', '--seed', str(args.seed + 1), '--selector-checkpoint', checkpoint,
                   '--grasp-checkpoint', grasp_checkpoint, '--json', evaluation_json, '--no-progress'])
    print('4/6 recording one episode')
    recording = os.path.join(out, 'episode.rrd')
    policies = evaluate.selector_policies({library.ROOT: checkpoint, library.GRASP: grasp_checkpoint},
                                          'multilevel', concepts, 'mask')
    record.record('multilevel', concepts, args.seed + 2, recording, policies=policies)
    print('5/6 benchmarking the environments')
    bench_json = os.path.join(out, 'bench_env.json')
    subprocess.run([sys.executable, '-m', 'launch.bench_env', '--steps', str(args.bench_steps),
                    '--json', bench_json], check=True)
    print('6/6 rendering start frames')
    frames = render_frames.render_start_frames(os.path.join(out, 'frames'))
    print('\noutputs:')
    print(f'  learning curves:  {os.path.join(selector_dir, "learning_curve.png")} (root), '
          f'{os.path.join(grasp_dir, "learning_curve.png")} (Grasp)')
    print(f'  training results: {os.path.join(selector_dir, "result.json")}, '
          f'{os.path.join(grasp_dir, "result.json")}')
    print(f'  evaluation:       {evaluation_json}')
    print(f'  rerun recording:  {recording}  (open with `rerun {recording}`)')
    print(f'  benchmark:        {bench_json}')
    print(f'  rendered frames:  {os.path.dirname(frames[0])}/')


if __name__ == '__main__':
    main()
