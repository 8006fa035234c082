"""The decentralized second-order formation controller (Problem 4) and its stability analysis.

Submodules
----------
controller  FormationGoal, ControllerGains, SwarmState, initial_state, execute_goal; the per-agent
            message-passing form and the stacked sparse form of eq. (sc_ss)
stability   Theorem 1's bound delta1 delta2 / 2 vs the exact spectral radius and largest stable k_p

Import what you need from the submodules, e.g. ``from hsiopt.swarm.controller import execute_goal``.
"""
