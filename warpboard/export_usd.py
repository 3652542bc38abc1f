"""USD export of animated boards (see the USD issue). Not implemented yet."""
