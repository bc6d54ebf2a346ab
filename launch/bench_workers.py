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

With `--envs-per-worker K` it measures instead TRPO with `--workers` processes of K environments each,
stepped in lockstep with one policy forward pass a step (`agents.trpo.vector_rollout`), against as many
processes of one environment each, in alternating rounds, beside the task's random-action rate:

  python -m launch.bench_workers --concept orient --workers 2 --envs-per-worker 4 --rounds 3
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
    parser.add_argument('--envs-per-worker', type=common.count, default=None, metavar='K',
                        help='compare K lockstep environments per worker with one (no Ray, no simulation)')
    parser.add_argument('--ray-address', default=None, metavar='auto|HOST:PORT')
    parser.add_argument('--json', default=None, type=common.output_file)
    args = parser.parse_args(argv)
    try:
        counts = [common.count(c) for c in args.simulate.split(',')]
        batches = [common.count(b) for b in args.batches.split(',')]
    except argparse.ArgumentTypeError as e:
        parser.error(f'--simulate and --batches take integers separated by commas: {e}')

    if args.envs_per_worker is not None:
        lockstep = worker_scaling.lockstep_throughput(args.concept, args.workers, args.envs_per_worker,
                                                      args.updates, args.rounds, args.batch)
        print(worker_scaling.format_lockstep(lockstep))
        if args.json:
            common.write_json(args.json, dict(lockstep=lockstep))
        return dict(lockstep=lockstep)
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
