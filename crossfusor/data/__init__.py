"""Data: the NGSIM and pair-file readers, platoons, windows, the time-block split, history
filters and the platoon cache. SI units inside; feet only where the readers meet the files."""
