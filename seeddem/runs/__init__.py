"""Running YADE scenes: the runner, studies, the run catalogue, archives, checkpoints, input checks."""
