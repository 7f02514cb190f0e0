"""The track along x: support profiles, random fields and ramps, irregularity spectra and synthesis, ground truth along x."""
