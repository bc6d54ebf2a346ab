"""DQN (Mnih et al., 2015; double-Q, van Hasselt et al., 2016) as in Baselines deepq."""

from agents.dqn.agent import DQN
from agents.dqn.config import DQNConfig
from agents.dqn.networks import DQNNetworks, make_networks
from agents.dqn.replay import ReplayBuffer, Transitions
