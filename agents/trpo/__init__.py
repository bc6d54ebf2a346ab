"""TRPO (Schulman et al., 2015) as in OpenAI Baselines' trpo_mpi, for control concepts."""

from agents.trpo.agent import TRPO
from agents.trpo.config import TRPOConfig
from agents.trpo.networks import TRPONetworks, make_networks
from agents.trpo.workers import (Batch, InProcessWorkers, LocalProcessWorkers,
                                 RolloutWorkers)
