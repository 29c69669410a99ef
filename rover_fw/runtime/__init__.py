"""Runtime: the concurrent pipeline, safety supervisor, recorder and ground-station link."""
