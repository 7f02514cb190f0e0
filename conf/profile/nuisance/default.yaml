# Nuisance at ballast / sleeper level (counts per run; factors are 1 away from defects).
fouled_ballast:           # k_ba multiplier > 1: fouled ballast is stiffer (documented choice)
  count: {min: 0, max: 2}
  length_m: {min: 5.0, max: 30.0}
  k_ba_factor: {min: 1.2, max: 2.0}
  taper_m: 1.0
hanging_sleepers:         # strong local loss of the sleeper-level spring
  count: {min: 0, max: 3}
  n_sleepers: {min: 1, max: 3}
  k_sl_factor: {min: 0.2, max: 0.5}
  sleeper_spacing_m: 0.5
  taper_m: 0.25
