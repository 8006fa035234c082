"""The intention decoder (Problem 1): Myo armband sources, recordings, gesture and arm decoding.

This subpackage depends on nothing else in hsiopt except :mod:`hsiopt.errors` and :mod:`hsiopt.io`.
The data model shared by every source is in :mod:`hsiopt.myo.samples`.
"""
