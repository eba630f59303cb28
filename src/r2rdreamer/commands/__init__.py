"""Sub-commands of the ``r2rdreamer`` CLI, one module per domain."""
