"""Helpers with no domain of their own: the typed mapping parser, process-pool helpers, plots."""
