"""Helpers with no domain of their own: process-pool helpers, plots, the device picker, the video writer."""
