"""The decentralized second-order formation controller (Problem 4) and its stability analysis."""
