"""Grasping by visual servoing on the projected arrow (seed Sec. 4)."""
