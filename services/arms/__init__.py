"""The arms service: the JACO hug controller (pure core) and its 100 Hz shell."""
