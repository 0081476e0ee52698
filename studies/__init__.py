"""studies: scenarios, the closed-loop simulation, comparisons, sweeps and the squadlift CLI."""
