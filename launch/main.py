"""The main job: benchmarks every task and saves a rendered frame of each.

  python -m launch.main [--out outputs]

Writes `OUT/bench_env.json` (the figures `launch.bench_env` prints) and `OUT/frames/*.png`, then says
where each output is. Until concept networks are trained, this is what the project's main command runs.
"""

import argparse
import os
import subprocess
import sys

os.environ.setdefault('MUJOCO_GL', 'egl')

from launch import render_frames  # pylint: disable=g-import-not-at-top


def main():
  parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  parser.add_argument('--out', default='outputs')
  parser.add_argument('--steps', type=int, default=3000, help='benchmark steps per measurement')
  args = parser.parse_args()
  os.makedirs(args.out, exist_ok=True)
  bench_json = os.path.join(args.out, 'bench_env.json')
  subprocess.run([sys.executable, '-m', 'launch.bench_env', '--steps', str(args.steps),
                  '--json', bench_json], check=True)
  frames = render_frames.render_start_frames(os.path.join(args.out, 'frames'))
  print(f'\nbenchmark figures: {bench_json}')
  print(f'rendered frames:   {os.path.dirname(frames[0])}/ ({len(frames)} PNG files)')


if __name__ == '__main__':
  main()
