"""Completion backends: masked control video -> RGB (base.py: the interface and composition)."""
