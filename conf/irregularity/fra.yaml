# Track vertical irregularity: FRA spectrum, class 6 (best track; 1 = worst), one-sided in
# Omega >= 0 (rad/m), A_v in cm^2 rad/m converted to SI, continued down to 0.2 m
# (v/0.2 m = 111 Hz at 80 km/h), plus the ISO 3095:2013 rail roughness limit.
# See pipeline/track/irregularity.py and docs/model.md.
spectrum: fra                 # german_low | german_high | fra | none
fra_class: 6                  # 1..6, only with spectrum: fra
wavelength_min_m: 0.2         # shortest synthesized wavelength
wavelength_max_m: 150.0       # longest synthesized wavelength
dx_m: 0.025                   # profile grid; must be <= wavelength_min_m / 4
roughness:
  enabled: true
  model: iso3095              # ISO 3095:2013 limit, one-third octave levels dB re 1 um
  offset_db: 0.0              # added to every band level (e.g. +10 for a rough rail)
