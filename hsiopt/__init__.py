"""hsiopt: gesture-based human-swarm interaction for formation control.

After Suresh & Martinez, "Gesture based Human-Swarm Interactions for Formation Control using
interpreters" (IFAC-PapersOnLine 51(34), 2018).

Subpackages (imported on demand, nothing heavy is loaded here):

- :mod:`hsiopt.graphs`  nu-disk graphs, Laplacians, Metropolis weights, connectivity costs
- :mod:`hsiopt.swarm`   the distributed JOR + dynamic-consensus formation controller (Problem 4)
- :mod:`hsiopt.hid`     behaviour specifier (Problem 2) and Human-Interpretable-Dynamics planner (Problem 3)
- :mod:`hsiopt.dslqr`   a general discrete-time switched LQR engine
- :mod:`hsiopt.myo`     Myo armband over BLE, recordings, synthetic armband, HMM/Kalman decoding (Problem 1)
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
