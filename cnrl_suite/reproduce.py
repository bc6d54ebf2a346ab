"""The whole concept network from scratch: the paper's pipeline, stage by stage, resumable.

    from cnrl_suite import reproduce

    reproduce.Pipeline('runs/reproduce-0', seed=0).run()

Stages, in the order their inputs need (`STAGES`): Orient, Lift, Stack's starts recorded from the
network under this run's Orient and Lift, Stack on them, Stack trained on at another seed (kept if it
does as well in its task), the scripted Lift cloned where the network hands Lift over (it replaces the
Lift), that clone fine-tuned inside the network (kept if the network does better), then again with
reward terms for a grasp at the prism's centre and deep in the hand (kept likewise), the Grasp selector,
the root over it, two 500-episode evaluations of the network (masking children outside their regions,
and without masks, as the paper evaluated) on a seed no training drew, and the report. Each stage runs
its recipe (`cnrl_suite.recipes`) into `DIR/runs/<stage>`; trained concepts go to `DIR/weights/`, where
the later stages read them. A control concept that ships short of the success target in its task is
trained again at a seed of its own, in `DIR/runs/<stage>-attempt-2`, and if both fall short, the better
trained on for the recipe's samples again, in `DIR/runs/<stage>-attempt-3` (`Budget.concept_attempts`,
`Budget.fresh_attempts`); the best is kept. `DIR/pipeline.json` records each finished stage
(atomically), so a run started again skips the finished stages and resumes the running one from its last
checkpoint: a training stage from its own, the others (recording starts, evaluating, reporting) from
their beginning.
"""

import dataclasses
import os
import platform
import time
from typing import List, Optional, Sequence

import numpy as np

from agents import checkpointing
from agents.trpo import config as trpo_config
from cnrl_suite import benchmark
from cnrl_suite import evaluation
from cnrl_suite import handoffs
from cnrl_suite import learned
from cnrl_suite import library
from cnrl_suite import recipes
from cnrl_suite import seeding
from cnrl_suite import training
from cnrl_suite.training import in_network
from cnrl_suite.training import runs
from cnrl_suite.training import selector as selector_training
from cnrl_suite.training import shipping
from tasks.shared import recorded_starts

STAGES = ('orient', 'lift', 'stack_handoffs', 'stack', 'stack_fine_tune', 'lift_clone', 'lift_in_network',
          'lift_centring', 'grasp_selector', 'root_selector', 'evaluation', 'report')
NEEDS = {'lift': (), 'orient': (), 'stack_handoffs': ('orient', 'lift'), 'stack': ('stack_handoffs',),
         'stack_fine_tune': ('stack',), 'lift_clone': ('orient', 'lift', 'stack_handoffs'),
         'lift_in_network': ('lift_clone', 'stack_fine_tune'), 'lift_centring': ('lift_in_network',),
         'grasp_selector': ('orient', 'lift_centring'),
         'root_selector': ('grasp_selector', 'stack_fine_tune'), 'evaluation': ('root_selector',),
         'report': ('evaluation',)}
# Each stage's number in its seed (`stage_seed`), fixed when the stage was added, so that a new stage
# leaves the others' seeds as they were.
SEED_NUMBERS = {'orient': 0, 'lift': 1, 'stack_handoffs': 2, 'stack': 3, 'grasp_selector': 4, 'root_selector': 5,
                'evaluation': 6, 'report': 7, 'lift_clone': 8, 'lift_in_network': 9, 'stack_fine_tune': 10,
                'lift_centring': 11}
STATE_FILE = 'pipeline.json'
CONCEPT_CHECKPOINT = 'trpo.npz'  # A concept run's last checkpoint, which a later attempt trains on from.


def _best(attempts: List[dict]) -> int:
    """The index of the attempt that shipped best, the first of equals."""
    return max(range(len(attempts)), key=lambda k: (attempts[k]['shipped_success_rate'], -k))


@dataclasses.dataclass(frozen=True)
class Budget:
    """How much each stage runs: the recipes' own budgets (`FULL`), or a tiny one that runs every stage
    end to end in a minute or two (`SMOKE`). None keeps the recipe's value."""
    name: str
    concept_steps: Optional[int] = None
    concept_eval_every: Optional[int] = None
    concept_eval_episodes: Optional[int] = None
    ship_episodes: int = 100  # Each trained concept's evaluation in its task, as `ship_weights` runs it.
    # Trainings of a control concept, each at a seed of its own, until one ships at the success target
    # (`runs.SUCCESS_TARGET`) in its task; the best is kept. The first `fresh_attempts` start from
    # nothing, the later ones go on from the best one's last checkpoint. Choice: 3 and 2, another seed
    # for a run stalled below the target, which would hold back every later stage, then more samples
    # for the better of the two.
    concept_attempts: int = 3
    fresh_attempts: int = 2
    handoff_episodes: Optional[int] = None
    handoff_task_episodes: Optional[int] = None
    selector_max_env_steps: Optional[int] = None
    selector_eval_every: int = selector_training.EVAL_EVERY_EPISODES
    selector_eval_episodes: int = selector_training.EVAL_EPISODES
    evaluation_episodes: int = 500
    bench_steps: int = 3000  # `launch.bench_env`'s measure of the machine, before the first stage.
    bench_rounds: int = 3
    # Without hand-offs (a tiny run's concepts never reach Stack), train Stack on its task's own starts.
    handoffs_required: bool = True
    clone_episodes: Optional[int] = None  # The scripted Lift's episodes, and the clone's evaluation.
    clone_eval_episodes: Optional[int] = None
    in_network_steps: Optional[int] = None  # Lift's TRPO samples in the network, and the deciding episodes.
    in_network_episodes: Optional[int] = None
    # Which network hands Lift over to the clone's demonstrations and its fine-tuning: the one being
    # trained, or (a tiny run's Orient never succeeds) the scripted one.
    lift_handoff_concepts: str = 'learned'

    def __post_init__(self):
        if self.concept_attempts < 1 or self.fresh_attempts < 1:
            raise ValueError(f'Budget needs concept_attempts and fresh_attempts of 1 or more, got '
                             f'{self.concept_attempts} and {self.fresh_attempts}')


FULL = Budget('full')
SMOKE = Budget('smoke', concept_steps=2048, concept_eval_every=1, concept_eval_episodes=2, ship_episodes=2,
               handoff_episodes=2, handoff_task_episodes=1, selector_max_env_steps=200, selector_eval_every=2,
               selector_eval_episodes=2, evaluation_episodes=2, bench_steps=100, bench_rounds=1,
               handoffs_required=False, clone_episodes=2, clone_eval_episodes=2, in_network_steps=2048,
               in_network_episodes=2, lift_handoff_concepts='scripted')


def cpu_name() -> str:
    try:
        with open('/proc/cpuinfo') as f:
            for line in f:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


class Pipeline:
    """The pipeline's folder, its settings and its finished stages.

    Args:
      out_dir: the run's folder.
      seed: every stage's seed is derived from it (`stage_seed`).
      workers: TRPO rollout processes (None: one per core).
      budget: `FULL` or `SMOKE`.
    """

    def __init__(self, out_dir: str, seed: int, workers: Optional[int] = None, budget: Budget = FULL):
        self.out_dir, self.seed, self.workers, self.budget = out_dir, seed, workers, budget
        self.settings = dict(seed=seed, workers=workers, budget=budget.name)
        self.state_path = os.path.join(out_dir, STATE_FILE)
        self.state = dict(settings=self.settings, stages={})
        if os.path.exists(self.state_path):
            stored = runs.read_json(self.state_path)
            if stored.get('settings') != self.settings:
                raise ValueError(f'{out_dir} holds a pipeline run with other settings ({stored.get("settings")}, '
                                 f'not {self.settings}); use another folder or the same flags')
            self.state = stored
        self.weights_dir = os.path.join(out_dir, 'weights')
        self.handoffs_path = os.path.abspath(os.path.join(out_dir, recipes.STACK_HANDOFFS))

    # Bookkeeping.
    def path(self, *parts: str) -> str:
        return os.path.join(self.out_dir, *parts)

    def stage_seed(self, stage: str, *index: int) -> int:
        """The seed of a stage (and of its parts, by `index`): its own stream of the pipeline's seed."""
        return seeding.derive(self.seed, 'stage', SEED_NUMBERS[stage], *index)

    def done(self, stage: str) -> bool:
        return stage in self.state['stages']

    def _finish(self, stage: str, record: dict, seconds: float) -> None:
        self.state['stages'][stage] = dict(record, wall_seconds=round(seconds, 1))
        os.makedirs(self.out_dir, exist_ok=True)
        runs.write_json_atomically(self.state_path, self.state)

    def run(self, stages: Sequence[str] = STAGES) -> dict:
        """Runs `stages` (in pipeline order), skipping finished ones; returns the pipeline's state."""
        unknown = sorted(set(stages) - set(STAGES))
        if unknown:
            raise ValueError(f'unknown stages {unknown}; the stages are {", ".join(STAGES)}')
        chosen = [s for s in STAGES if s in stages]
        for stage in chosen:
            missing = [n for n in NEEDS[stage] if not self.done(n) and n not in chosen]
            if missing:
                raise ValueError(f'stage {stage!r} needs {missing} first: run them too (--stages '
                                 f'{",".join(missing + [stage])})')
        if 'machine' not in self.state:
            self._measure_machine()
        start = time.perf_counter()
        for number, stage in enumerate(chosen, start=1):
            if self.done(stage):
                print(f'[{number}/{len(chosen)}] {stage}: finished earlier, skipped')
                continue
            print(f'[{number}/{len(chosen)}] {stage} (pipeline wall time so far '
                  f'{self.wall_seconds() / 60:.1f} min)', flush=True)
            stage_start = time.perf_counter()
            record = getattr(self, f'_{stage}')()
            self._finish(stage, record, time.perf_counter() - stage_start)
            print(f'[{number}/{len(chosen)}] {stage} done in {self.state["stages"][stage]["wall_seconds"]:.0f} s',
                  flush=True)
        print(f'{len(chosen)} stages in {(time.perf_counter() - start) / 60:.1f} min this time; '
              f'{self.wall_seconds() / 60:.1f} min of stage wall time in all')
        return self.state

    def wall_seconds(self) -> float:
        return sum(s['wall_seconds'] for s in self.state['stages'].values())

    def _measure_machine(self) -> None:
        figures = benchmark.benchmark_tasks(['grasp_and_stack'], steps=self.budget.bench_steps,
                                            rounds=self.budget.bench_rounds,
                                            dm_control_reference=False)['tasks']['grasp_and_stack']
        self.state['machine'] = dict(cpu=cpu_name(), cores=os.cpu_count(),
                                     grasp_and_stack_ceiling=round(figures['ceiling']),
                                     grasp_and_stack_steps_per_second=round(figures['steps_per_second']))
        os.makedirs(self.out_dir, exist_ok=True)
        runs.write_json_atomically(self.state_path, self.state)

    # Stages.
    def _concept(self, recipe: recipes.ConceptRecipe, recorded: Optional[str] = None) -> dict:
        """Trains `recipe`'s concept and, while the shipped concept falls short of the success target in
        its task (up to the budget's attempts), trains it again at a fresh seed, from nothing or (after
        the budget's fresh attempts) on from the best attempt's last checkpoint; ships the best attempt
        (the first of equals) into the weights."""
        attempts = []
        for attempt in range(self.budget.concept_attempts):
            init_from = None
            if attempt >= self.budget.fresh_attempts:
                init_from = os.path.join(attempts[_best(attempts)]['run'], CONCEPT_CHECKPOINT)
            if attempts:
                print(f'{recipe.concept}: {100 * attempts[-1]["shipped_success_rate"]:.0f}% in its task, short of '
                      f'{100 * runs.SUCCESS_TARGET:.0f}%: training it again, '
                      + (f'on from {init_from}' if init_from else 'from nothing at another seed'))
            attempts.append(self._concept_attempt(recipe, recorded, attempt, init_from))
            if attempts[-1]['shipped_success_rate'] >= runs.SUCCESS_TARGET:
                break
        best = _best(attempts)
        if best != len(attempts) - 1:  # Its weights were overwritten by a later attempt's: ship it again.
            print(f'{recipe.concept}: keeping attempt {best + 1} of {len(attempts)}')
            self._ship(recipe, attempts[best]['run'])
        return dict(attempts[best], attempt=best + 1, attempts=attempts)

    def _concept_attempt(self, recipe: recipes.ConceptRecipe, recorded: Optional[str], attempt: int,
                         init_from: Optional[str] = None) -> dict:
        """One training of `recipe`'s concept, shipped into the weights: the first at the stage's seed in
        `runs/<concept>`, the k-th after it at a seed of its own in `runs/<concept>-attempt-<k+1>`,
        starting from `init_from` (a checkpoint in this run's folder) when given."""
        seed = self.stage_seed(recipe.concept) if attempt == 0 else self.stage_seed(recipe.concept, 2, attempt)
        run = os.path.join('runs', recipe.concept if attempt == 0 else f'{recipe.concept}-attempt-{attempt + 1}')
        return self._train_concept(recipe, recorded, run, seed, self.budget.concept_steps or recipe.steps,
                                   init_from, stage=recipe.concept)

    def _train_concept(self, recipe: recipes.ConceptRecipe, recorded: Optional[str], run: str, seed: int,
                       steps: int, init_from: Optional[str], stage: str) -> dict:
        """`steps` TRPO samples of `recipe`'s run into `run` at `seed` (from `init_from`, a checkpoint in
        this run's folder, when given), shipped into the weights."""
        b = self.budget
        config = training.ConceptTrainingConfig(
            recipe.concept, steps=steps, task_overrides=recipe.overrides(recorded),
            workers=self.workers, eval_every=b.concept_eval_every or recipe.eval_every,
            eval_episodes=b.concept_eval_episodes or recipe.eval_episodes,
            replay_failed_starts=recipe.replay_failed_starts, init_from=init_from and self.path(init_from))
        # From `init_from` too: that checkpoint was trained with the recipe's config.
        trpo = dataclasses.replace(trpo_config.TRPOConfig(), **recipe.trpo_overrides)
        result = training.train_concept(config, trpo, self.path(run), seed, progress_bar=True,
                                        command=f'launch.reproduce stage {stage} (seed {seed})')
        shipped = self._ship(recipe, run)
        return dict(run=run, seed=seed, env_steps=result.env_steps, env_steps_to_95=result.env_steps_to_95,
                    final_success_rate=result.final_success_rate,
                    agent_share_of_wall_time=round(result.agent_share_of_wall_time, 3),
                    shipped_success_rate=shipped['evaluation']['success_rate'],
                    shipped_episodes=shipped['evaluation']['episodes'], recorded_starts=recorded,
                    init_from=init_from)

    def _ship(self, recipe: recipes.ConceptRecipe, run: str) -> dict:
        """Ships the last checkpoint of the concept's run `run` into the weights, evaluated in its task on
        the same episodes whichever attempt it is."""
        return shipping.ship_concept(self.path(run), self.weights_dir, 'last', self.budget.ship_episodes,
                                     self.stage_seed(recipe.concept, 1))

    def _orient(self) -> dict:
        return self._concept(recipes.ORIENT)

    def _lift(self) -> dict:
        return self._concept(recipes.LIFT)

    def _stack_recipe(self):
        """Stack's recipe and its recorded starts; without hand-offs, the recipe on its task's own starts."""
        recorded = self.state['stages']['stack_handoffs']['starts'] and self.handoffs_path
        if not recorded:
            return dataclasses.replace(recipes.STACK, recorded_start_share=0.0), None
        return recipes.STACK, recorded

    def _stack(self) -> dict:
        recipe, recorded = self._stack_recipe()
        if not recorded:
            print('no hand-offs were recorded: Stack trains on its task\'s own starts')
        return self._concept(recipe, recorded)

    def _stack_fine_tune(self) -> dict:
        """The kept Stack run trained on from its last checkpoint (`recipes.STACK_FINE_TUNE`), shipped if
        it does at least as well in its task on the same episodes; else the Stack before it is shipped
        again."""
        recipe, recorded = self._stack_recipe()
        before = self.state['stages']['stack']
        init_from = os.path.join(before['run'], CONCEPT_CHECKPOINT)
        steps = self.budget.concept_steps or recipes.STACK_FINE_TUNE.steps
        record = self._train_concept(recipe, recorded, os.path.join('runs', 'stack_fine_tune'),
                                     self.stage_seed('stack_fine_tune'), steps, init_from, 'stack_fine_tune')
        kept = record['shipped_success_rate'] >= before['shipped_success_rate']
        if not kept:
            print(f'stack_fine_tune: {100 * record["shipped_success_rate"]:.0f}% in its task, short of the '
                  f'{100 * before["shipped_success_rate"]:.0f}% before it: shipping {before["run"]} again')
            self._ship(recipe, before['run'])
        return dict(record, kept=kept, shipped_success_rate_before=before['shipped_success_rate'])

    def _stack_handoffs(self) -> dict:
        """The network's hand-offs to Stack, under this run's Orient and Lift (Stack scripted: it is
        not trained yet, and its first start in an episode comes before it acts)."""
        recipe, b = recipes.STACK_STARTS, self.budget
        episodes = b.handoff_episodes or recipe.episodes
        network = library.build('multilevel', 'mixed', weights_dir=self.weights_dir)
        seed = self.stage_seed('stack_handoffs')
        recorder, successes = handoffs.network_starts('stack', network, episodes, seed, progress=True)
        starts = len(recorder.physics_states)
        if starts:
            arrays = recorded_starts.to_arrays(recorder.physics_states, f'launch.reproduce stage stack_handoffs '
                                               f'({episodes} episodes, seed {seed})',
                                               learned.weights_digests(self.weights_dir))
            checkpointing.write_atomically(self.handoffs_path, lambda f: np.savez(f, **arrays))
        elif b.handoffs_required:
            raise RuntimeError(f'the network never reached Stack in {episodes} episodes: Orient or Lift did '
                               f'not learn (see {self.path("runs")})')
        return dict(episodes=episodes, starts=starts, network_successes=successes, seed=seed)

    def _lift_clone(self) -> dict:
        """The scripted Lift's successful episodes from the network's hand-offs (under this run's Orient),
        fitted into a TRPO policy of the Lift recipe's config; it replaces the Lift in the weights."""
        recipe, b = recipes.LIFT_CLONE, self.budget
        lift = recipes.concept_recipe(recipe.concept)
        config = training.ConceptCloningConfig(
            recipe.concept, episodes=b.clone_episodes or recipe.episodes, task_overrides=lift.task_overrides,
            network_handoffs=recipe.network_handoffs, handoff_weights=self.weights_dir,
            handoff_concepts=b.lift_handoff_concepts, eval_episodes=b.clone_eval_episodes or recipe.eval_episodes)
        trpo = dataclasses.replace(trpo_config.TRPOConfig(), **lift.trpo_overrides)
        seed, out = self.stage_seed('lift_clone'), self.path('runs', 'lift_clone')
        cloned = training.clone_concept(config, trpo, out, seed,
                                        command=f'launch.reproduce stage lift_clone (seed {seed})')
        shipping.ship_clone(out, self.weights_dir)
        return dict(episodes=cloned['demonstrations']['episodes_run'],
                    demonstrations=cloned['demonstrations']['successful_episodes'],
                    demonstrator_success_rate=cloned['demonstrations']['demonstrator_success_rate'],
                    success_rate=cloned['evaluation']['success_rate'], eval_episodes=cloned['evaluation']['episodes'])

    def _lift_in_network(self) -> dict:
        """The cloned Lift fine-tuned on the network's live hand-offs; kept if the network does better."""
        return self._in_network('lift_in_network', recipes.LIFT_IN_NETWORK)

    def _lift_centring(self) -> dict:
        """That Lift fine-tuned again with reward terms for a grasp at the prism's centre along its long
        axis and deep in the hand (`recipes.LIFT_CENTRING`); kept if the network does better."""
        return self._in_network('lift_centring', recipes.LIFT_CENTRING)

    def _in_network(self, stage: str, recipe: recipes.InNetworkRecipe) -> dict:
        b = self.budget
        config = in_network.InNetworkConfig(
            concepts=recipe.concepts, rounds=recipe.rounds, steps=b.in_network_steps or recipe.steps,
            eval_every=b.concept_eval_every or recipe.eval_every,
            eval_episodes=b.concept_eval_episodes or recipe.eval_episodes,
            network_episodes=b.in_network_episodes or recipe.network_episodes, network_seed=recipe.network_seed,
            ship_episodes=b.ship_episodes, start_weights=self.weights_dir, workers=self.workers,
            handoff_concepts=b.lift_handoff_concepts, task_changes=recipe.task_changes)
        run = in_network.InNetworkTraining(self.path('runs', stage), config, self.stage_seed(stage))
        state = run.run(progress_bar=True)
        in_network.copy_weights(run.weights, self.weights_dir)  # The kept weights (a copy of ours where none was).
        return dict(env_steps=sum(s['training_env_steps'] for s in state['steps']),
                    network_episodes=config.network_episodes, network_seed=config.network_seed,
                    network_before=state['start']['network']['successes'], network_after=run.successes,
                    kept=[s['concept'] for s in state['steps'] if s['kept']])

    def _selector(self, recipe: recipes.SelectorRecipe, grasp_checkpoint: Optional[str] = None) -> dict:
        b = self.budget
        config = training.SelectorTrainingConfig(
            network='multilevel', concepts='learned', selector=recipe.selector,
            max_env_steps=b.selector_max_env_steps or recipe.max_env_steps, stop_at_target=recipe.stop_at_target,
            eval_every=b.selector_eval_every, eval_episodes=b.selector_eval_episodes,
            grasp_checkpoint=grasp_checkpoint, weights_dir=self.weights_dir)
        name = f'{recipe.selector}_selector' if recipe.selector != library.ROOT else 'root_selector'
        result = training.train_selector(config, recipe.dqn, self.path('runs', name),
                                         self.stage_seed(name), progress_bar=True)
        return dict(checkpoint=result.checkpoint, env_steps=result.env_steps,
                    env_steps_to_95=result.env_steps_to_95, decisions_to_95=result.decisions_to_95,
                    final_success_rate=result.final_success_rate)

    def _grasp_selector(self) -> dict:
        return self._selector(recipes.GRASP)

    def _root_selector(self) -> dict:
        return self._selector(recipes.ROOT, self.state['stages']['grasp_selector']['checkpoint'])

    def checkpoints(self) -> dict:
        stages = self.state['stages']
        return {library.ROOT: stages['root_selector']['checkpoint'],
                library.GRASP: stages['grasp_selector']['checkpoint']}

    def network(self, invalid_child: str = 'mask'):
        policies = learned.dqn_selector_policies(self.checkpoints(), 'multilevel', 'learned', 'mask',
                                                 self.weights_dir)
        return library.build('multilevel', 'learned', invalid_child=invalid_child, weights_dir=self.weights_dir,
                             **policies)

    def _evaluation(self) -> dict:
        seed = seeding.derive(self.seed, 'evaluation')
        record = dict(seed=seed)
        for invalid_child, name in (('mask', 'with_masks'), ('noop', 'without_masks')):
            measured = evaluation.evaluate_network(self.network(invalid_child), self.budget.evaluation_episodes,
                                                   seed, progress=True, description=f'evaluate {name}')
            print(measured.report())
            runs.write_json_atomically(self.path(f'evaluation_{name}.json'), measured.to_dict())
            record[name] = dict(successes=measured.successes, episodes=measured.episodes,
                                failed_episodes=[f['episode'] for f in measured.failed_episodes])
        return record

    def _report(self) -> dict:
        from cnrl_suite import reproduce_report  # pylint: disable=g-import-not-at-top
        return reproduce_report.write(self)


def stage_list(text: Optional[str]) -> List[str]:
    """`--stages` as a list: comma-separated stage names, or every stage."""
    if not text:
        return list(STAGES)
    chosen = [s.strip() for s in text.split(',') if s.strip()]
    unknown = sorted(set(chosen) - set(STAGES))
    if unknown or not chosen:
        raise ValueError(f'unknown stages {unknown or text!r}; the stages are {", ".join(STAGES)}')
    return chosen
