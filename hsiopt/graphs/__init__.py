"""Communication graphs of the swarm: nu-disk graphs, Laplacians, Metropolis weights, costs.

Submodules
----------
disk      :class:`DiskGraph` and :func:`disk_graph` (KD-tree construction, sparse matrices)
spectral  lambda_2 of the normalized and Metropolis Laplacians (dense or sparse eigensolvers)
costs     the planner's connectivity and communication costs J_CON and J_COM

Import what you need from the submodules, e.g. ``from hsiopt.graphs.disk import disk_graph``.
"""
