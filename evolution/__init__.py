"""Controller networks, genotype, SAGA, fitness, experiment runner (the evolution issue)."""
