"""The controller: the recurrent network (network.py), the genotype that encodes it and the
photoreceptors (genotype.py), and the hand-written Braitenberg controller (handwritten.py)."""
