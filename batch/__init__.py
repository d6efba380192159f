"""Sweeps, statistics, figures and the ``mesa-rtd`` command for the Multi-Joined Robot."""
