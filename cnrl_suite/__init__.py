"""CNRL Suite: Concept Network Reinforcement Learning on the JACO grasp-and-stack tasks.

  import cnrl_suite
  env = cnrl_suite.load('lift', seed=0)   # a dm_env.Environment
  cnrl_suite.TASKS                         # ('orient', 'lift', 'stack', 'grasp_and_stack')
"""

from tasks import load
from tasks import TASKS
from tasks import Outcome

__all__ = ('load', 'TASKS', 'Outcome')
