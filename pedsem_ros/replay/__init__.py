"""Offline replay of bags through the node graph under simulated time (``pedsem replay``)."""
