"""One module per node executable: parameters, topics and ports wired to a plain class."""
