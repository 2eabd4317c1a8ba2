"""Looking inside an evolved controller, as the paper's sections 5 and 6 do: variants of one
network run side by side on the same trials (variants.py), lesions of its inputs (lesions.py),
pruning by lesion (pruning.py), its fitness over wall heights (generalisation.py), its network
diagram (diagram.py), and all of them for one controller (analyse.py: ``sagabot analyse``)."""
