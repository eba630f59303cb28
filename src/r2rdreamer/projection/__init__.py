"""Occlusion-aware projection of the edited scene into masked control frames (paper sec. 3.2)."""
