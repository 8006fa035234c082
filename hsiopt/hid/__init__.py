"""The interpreter's behaviour specifier (Problem 2) and Human-Interpretable-Dynamics planner (Problem 3)."""
