"""Co-editing of objects and the end-effector trajectory in one world frame (paper, eq. 3)."""
