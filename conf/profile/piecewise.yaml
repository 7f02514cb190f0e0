# Piecewise sections, each with its own soil, joined by raised-cosine ramps centred on the
# boundaries (needs length_m >= n_sections.max x min_section_length_m).
defaults:
  - soil: nominal        # conf/profile/soil/: soil ranges and f1 band, shared
  - nuisance: default    # conf/profile/nuisance/: fouled ballast, hanging sleepers (or none)
  - _self_

kind: piecewise
piecewise:
  n_sections: {min: 2, max: 4}
  min_section_length_m: 50.0
  transition_length_m: {min: 5.0, max: 40.0}   # must be <= min_section_length_m
