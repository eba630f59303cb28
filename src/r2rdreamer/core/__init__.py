"""The data model every stage speaks: ``Episode`` and its streams, action layouts, lazy frame
sequences, disk-backed frame stores, and the input error (exit code 2)."""
