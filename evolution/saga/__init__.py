"""Harvey's SAGA: rank selection (selection.py), the LCS crossover on variable-length genotypes
(lcs.py, crossover.py), mutation (mutation.py), and one generation of them (generation.py)."""
