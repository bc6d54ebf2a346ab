"""Measures TRPO's rollout workers: Ray actors against local processes, and how throughput scales.

  python -m launch.bench_workers [--concept lift] [--workers 2] [--updates 10] [--rounds 5] \
      [--simulate 1,2,4,8,16,32,64,128,256] [--json runs/bench_workers.json]

First TRPO samples/s with `--workers` Ray actors against as many local processes, in alternating
rounds of `--updates` updates at the paper's batch of 1024 (same seed, so the same batches), and in
each round the task's own rate beside them: uniformly random actions in as many processes, resets
included, with local TRPO's samples/s as a share of it. Then the
parts of an update (`cnrl_suite.worker_scaling`): the step time on one worker, the learner's update time
at batches of 256 to 16384, the bytes sent and returned, and Ray's cost per actor call; and the real
TRPO agent on stand-in workers (threads that sleep for their share at the measured step time and return
recorded steps) for each `--simulate` worker count at batches 1024, 4096 and 16384, beside the model.
`--no-simulate` stops after the backends.
"""

import argparse

from cnrl_suite import worker_scaling
from launch import common


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--concept', default='lift', choices=('orient', 'lift', 'stack'))
    parser.add_argument('--workers', type=common.count, default=2)
    parser.add_argument('--batch', type=common.count, default=1024, help='steps per update of the backends (the paper: 1024)')
    parser.add_argument('--updates', type=common.count, default=10, help='timed updates per round')
    parser.add_argument('--rounds', type=common.count, default=5)
    parser.add_argument('--simulate', default='1,2,4,8,16,32,64,128,256', help='stand-in worker counts')
    parser.add_argument('--batches', default='1024,4096,16384', help='batch sizes of the simulation')
    parser.add_argument('--no-simulate', action='store_true')
    parser.add_argument('--ray-address', default=None, metavar='auto|HOST:PORT')
    parser.add_argument('--json', default=None, type=common.output_file)
    args = parser.parse_args(argv)
    try:
        counts = [common.count(c) for c in args.simulate.split(',')]
        batches = [common.count(b) for b in args.batches.split(',')]
    except argparse.ArgumentTypeError as e:
        parser.error(f'--simulate and --batches take integers separated by commas: {e}')

    backends = worker_scaling.backend_throughput(args.concept, args.workers, args.updates, args.rounds,
                                                 args.ray_address, args.batch)
    print(worker_scaling.format_backends(backends))
    figures = dict(backends=backends)
    if not args.no_simulate:
        parts = worker_scaling.measure_parts(args.concept, sorted({256, *batches}), ray_address=args.ray_address)
        print(worker_scaling.format_parts(parts))
        rows = worker_scaling.simulate(parts, counts, batches)
        print(worker_scaling.format_simulation(rows))
        limits = [worker_scaling.model_limits(parts, batch) for batch in batches]
        for limit in limits:
            print('model, ' + worker_scaling.format_limits(limit))
        figures.update(parts=parts, simulation=rows, limits=limits)
    if args.json:
        common.write_json(args.json, figures)
    return figures


if __name__ == '__main__':
    main()
