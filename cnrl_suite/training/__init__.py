"""Training a concept network's parts from Python: control concepts with TRPO (from scratch or from a
clone of a scripted one), selectors with DQN.

    from cnrl_suite import training

    concept = training.train_concept(training.ConceptTrainingConfig('lift', steps=1_000_000),
                                     out_dir='runs/lift-0', seed=0)
    clone = training.clone_concept(training.ConceptCloningConfig('lift'), out_dir='runs/clone-lift')
    selector = training.train_selector(training.SelectorTrainingConfig(concepts='learned'),
                                       out_dir='runs/root-0', seed=0)

Each run lives in its own folder (`runs.ResumableRun`) and resumes there after a kill.
"""

from cnrl_suite.training.cloning import ConceptCloningConfig
from cnrl_suite.training.cloning import clone_concept
from cnrl_suite.training.concept import ConceptTrainingConfig
from cnrl_suite.training.concept import ConceptTrainingResult
from cnrl_suite.training.concept import train_concept
from cnrl_suite.training.selector import SelectorTrainingConfig
from cnrl_suite.training.selector import SelectorTrainingResult
from cnrl_suite.training.selector import train_selector

__all__ = ('ConceptCloningConfig', 'clone_concept', 'ConceptTrainingConfig', 'ConceptTrainingResult', 'train_concept',
           'SelectorTrainingConfig', 'SelectorTrainingResult', 'train_selector')
