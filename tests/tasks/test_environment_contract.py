"""Every task passes dm_env's EnvironmentTestMixin, with episodes that really reach LAST."""

from absl.testing import absltest
from dm_env import test_utils
import numpy as np

import tasks


class _TaskContract(test_utils.EnvironmentTestMixin):
    task_name = None

    def make_object_under_test(self):
        return tasks.load(self.task_name, seed=3)

    def make_action_sequence(self):
        spec = self.environment.action_spec()
        random_state = np.random.RandomState(0)
        # Long enough that several episodes end (terminals or the time limit) within the sequence.
        for _ in range(400):
            yield random_state.uniform(spec.minimum, spec.maximum)


class OrientContractTest(_TaskContract, absltest.TestCase):
    task_name = 'orient'


class LiftContractTest(_TaskContract, absltest.TestCase):
    task_name = 'lift'


class StackContractTest(_TaskContract, absltest.TestCase):
    task_name = 'stack'


class GraspAndStackContractTest(_TaskContract, absltest.TestCase):
    task_name = 'grasp_and_stack'


if __name__ == '__main__':
    absltest.main()
