"""One ROS_DOMAIN_ID per test module that starts nodes (and one for conftest's runs that modules share),
so no module's graph hears another's.

Within one pytest run the modules get consecutive IDs; the block of IDs moves with the process id,
so two runs on one machine (two sessions, CI beside a developer) most likely use different blocks.
IDs stay in 1..224: Fast DDS derives its ports from the ID and runs out of them above 232.
"""
import os

MODULES = ("conftest", "test_examine_graph", "test_explorer_graph", "test_graph", "test_heart_graph", "test_learning",
           "test_node_contract", "test_nodes", "test_operator", "test_recorder_player", "test_replay",
           "test_replay_graph", "test_two_sites", "test_view")


def domain_id(module: str) -> int:
    """The ID of the test module named ``module`` (its ``__name__``) in this run."""
    block = (os.getpid() % (224 // len(MODULES))) * len(MODULES)  # as many blocks as fit below 225
    return 1 + block + MODULES.index(module.rsplit(".", 1)[-1])
