# session: filled in by its owner.
