"""Reports and figures: matplotlib lives here and nowhere else."""
