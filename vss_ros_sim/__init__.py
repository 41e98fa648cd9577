"""Simulated vsaUT-II rig: the plant, its effect catalogue and the plant node."""
