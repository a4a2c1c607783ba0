"""Learned CMOMMT controllers (seed sections 2.3 and 2.4), pure numpy.

- Pessimistic lazy Q-learning: ``LazyMemory`` (situation, action, follower,
  utility pairs), ``PessimisticPolicy``, ``explore_lazy_memory`` (by default one
  exploration run read literally; pooled runs with gains and losses kept are a
  named option), controller ``make_lazyq``.
- VQQL: ``design_codebook`` (GLA with splitting), ``QTable`` (semi-Markov
  update), ``VqqlConfig``, ``train_vqql``, controller ``make_vqql``.

- Not a seed learner: the ``learned-forces`` controller's force-field family
  (``robot_agent.learning.force_family``); its cross-entropy search scores candidates with the
  whole in-process swarm (deploy.sim), so it lives in deploy (deploy/_policy_search.py, ``swarm train forces``).
- What the figures of deploy reuse: ``collect_vq_samples``, ``learn_q``, ``vqql_params``,
  ``training_scenario``; a policy file's ``read_header`` and ``resolve_policy_path``.

Defaults are the seed's; every addition is a named option (docs/controllers.md).
Training: ``swarm train lazyq|vqql|forces --out FILE`` (or ``python -m robot_agent.learning lazyq|vqql ...``,
the same CLI: ``robot_agent.learning.cli``: ``run``, ``main``, ``build_parser``).
"""

from . import _cli as cli
from . import force_family
from ._controllers import LazyQController, VqqlController, make_lazyq, make_vqql
from ._features import situation, vq_features
from ._gla import GlaResult, design_codebook, lloyd, nearest_code
from ._lazy import LazyMemory, PessimisticPolicy, nearest_indices, transition_utility
from ._policy import DEFAULT_POLICIES, POLICY_DIR, PolicyError, load_policy, read_header, resolve_policy_path, save_policy
from ._qlearning import QTable
from ._train import (VqqlConfig, collect_vq_samples, explore_lazy_memory, learn_q, train_lazyq, train_vqql,
                     training_scenario, vqql_params)

FACTORIES = {"lazyq": make_lazyq, "vqql": make_vqql}


def register(register_controller) -> None:
    """Hand both factories to a registry function ``register_controller(name, factory)``."""
    for name, factory in FACTORIES.items():
        register_controller(name, factory)


__all__ = [
    "DEFAULT_POLICIES", "FACTORIES", "GlaResult", "LazyMemory", "LazyQController", "POLICY_DIR",
    "PessimisticPolicy", "PolicyError", "QTable", "VqqlConfig", "VqqlController", "design_codebook",
    "explore_lazy_memory", "load_policy", "lloyd", "make_lazyq", "make_vqql", "nearest_code",
    "nearest_indices", "register", "save_policy", "situation", "train_lazyq", "train_vqql",
    "transition_utility", "vq_features",
    "cli", "force_family", "collect_vq_samples", "learn_q", "training_scenario", "vqql_params", "read_header",
    "resolve_policy_path",
]

