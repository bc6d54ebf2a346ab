"""The main job: train the two-level selector, evaluate it, record an episode, benchmark, render.

  python -m launch.main [--out outputs] [--concepts scripted|learned]

On a fresh 2-core machine this takes a few minutes. It trains the multilevel network's root selector
with DQN over frozen children (the paper's no-op variant for children chosen outside their validity
region), evaluates the trained network on 100 randomized episodes (masking such children, as a
deployed network does), records one episode as a rerun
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
from launch import evaluate  # pylint: disable=g-import-not-at-top
from launch import record  # pylint: disable=g-import-not-at-top
from launch import render_frames  # pylint: disable=g-import-not-at-top
from launch import train_selector  # pylint: disable=g-import-not-at-top


def _default_concepts():
    shipped = all(os.path.exists(os.path.join(learned.WEIGHTS_DIR, f'{n}.npz'))
                  for n in ('orient', 'lift', 'stack'))
    return 'learned' if shipped else 'scripted'


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', default='outputs')
    parser.add_argument('--concepts', choices=('scripted', 'learned', 'mixed'), default=None)
    parser.add_argument('--max-env-steps', type=int, default=22_000)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--bench-steps', type=int, default=3000)
    args = parser.parse_args()
    concepts = args.concepts or _default_concepts()
    out = args.out
    os.makedirs(out, exist_ok=True)
    selector_dir = os.path.join(out, 'selector')
    print(f'1/5 training the multilevel selector over {concepts} concepts ({args.max_env_steps} transitions)')
    train_selector.main(['--network', 'multilevel', '--concepts', concepts,
                         '--max-env-steps', str(args.max_env_steps), '--seed', str(args.seed),
                         '--out', selector_dir])
    print('2/5 evaluating the trained network on 100 episodes')
    evaluation_json = os.path.join(out, 'evaluation.json')
    checkpoint = os.path.join(selector_dir, 'dqn.npz')
    evaluate.main(['--network', 'multilevel', '--concepts', concepts, '--invalid-child', 'mask',
                   '--episodes', '100', '--seed', str(args.seed + 1), '--selector-checkpoint', checkpoint,
                   '--json', evaluation_json])
    print('3/5 recording one episode')
    recording = os.path.join(out, 'episode.rrd')
    policy = evaluate.root_policy_from_checkpoint(checkpoint, 'multilevel', concepts, 'mask')
    record.record('multilevel', concepts, args.seed + 2, recording, root_policy=policy)
    print('4/5 benchmarking the environments')
    bench_json = os.path.join(out, 'bench_env.json')
    subprocess.run([sys.executable, '-m', 'launch.bench_env', '--steps', str(args.bench_steps),
                    '--json', bench_json], check=True)
    print('5/5 rendering start frames')
    frames = render_frames.render_start_frames(os.path.join(out, 'frames'))
    print('\noutputs:')
    print(f'  learning curve:   {os.path.join(selector_dir, "learning_curve.png")}')
    print(f'  training result:  {os.path.join(selector_dir, "result.json")}')
    print(f'  evaluation:       {evaluation_json}')
    print(f'  rerun recording:  {recording}  (open with `rerun {recording}`)')
    print(f'  benchmark:        {bench_json}')
    print(f'  rendered frames:  {os.path.dirname(frames[0])}/')


if __name__ == '__main__':
    main()
