"""The whole concept network from scratch, in one command: every concept and selector, evaluated.

  python -m launch.reproduce --out runs/reproduce-0 --seed 0 [--workers 2] [--stages orient,lift] [--smoke]

Runs the paper's pipeline with the recipes the shipped network was made with (`cnrl_suite.recipes`):
Orient, Lift, Stack's starts recorded from the network under this run's Orient and Lift, Stack on them
and then trained on at another seed, the scripted Lift cloned where the network hands Lift over and
fine-tuned in the network (the Lift the network then runs), the Grasp selector, the root over it, 500
episodes with masks and 500 without on a seed no training drew, and `OUT/report.md` (learning curves,
samples and wall time per stage, the network's failed episodes with their activations, the paper's
figures beside them, a rerun recording and a video). It prints the stage, a bar and the time left.
Started again with the same flags it skips the finished stages and resumes the running one from its last
checkpoint, after any kill. `--stages` runs some stages (with what they need already finished); `--smoke`
runs every stage on a tiny budget.
"""

import argparse

from cnrl_suite import reproduce
from launch import common


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', type=common.output_folder, required=True)
    parser.add_argument('--seed', type=common.seed, default=0)
    parser.add_argument('--workers', type=common.non_negative, default=None,
                        help='TRPO rollout processes (default: one per core)')
    parser.add_argument('--stages', default=None,
                        help=f'comma-separated, from: {", ".join(reproduce.STAGES)} (default: all)')
    parser.add_argument('--smoke', action='store_true', help='every stage on a tiny budget')
    args = parser.parse_args(argv)
    try:
        stages = reproduce.stage_list(args.stages)
        pipeline = reproduce.Pipeline(args.out, args.seed, args.workers,
                                      reproduce.SMOKE if args.smoke else reproduce.FULL)
        pipeline.run(stages)
    except ValueError as e:
        parser.error(str(e))
    if pipeline.done('report'):
        print(f'report: {pipeline.path("report.md")}')
    return pipeline.state


if __name__ == '__main__':
    main()
