# No track irregularity and no rail roughness: z(x) = 0. For debugging and static checks
# only: nothing excites the subgrade mode (the excitation check is skipped for it).
spectrum: none
fra_class: null
wavelength_min_m: 0.2
wavelength_max_m: 150.0
dx_m: 0.025
roughness:
  enabled: false
  model: iso3095
  offset_db: 0.0
