"""Scene lifting: a source frame split into task-object, robot and environment point sets."""
