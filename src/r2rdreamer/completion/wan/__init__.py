"""The learned completion backend: Wan2.2 with a dense projection-control branch (paper sec. 3.3)."""
