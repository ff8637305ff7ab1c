"""Data: the NGSIM and pair-file readers, platoons, windows, the time-block split, history
filters, the training perturbations (`augment`: sensor noise, length errors, a missing
follower) and the platoon cache. SI units inside; feet only where the readers meet the files."""
