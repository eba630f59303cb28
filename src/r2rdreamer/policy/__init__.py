"""Policies trained on our datasets (lerobot's Diffusion Policy) and judged in the simulator."""
