# Homogeneous soil with local soft spots: E (1 - depth w(x)), w a raised-cosine bump
# (plateau_fraction of the length flat at full depth).
defaults:
  - soil: nominal        # conf/profile/soil/: soil ranges and f1 band, shared
  - nuisance: default    # conf/profile/nuisance/: fouled ballast, hanging sleepers (or none)
  - _self_

kind: soft_spots
soft_spots:
  count: {min: 1, max: 3}
  length_m: {min: 3.0, max: 30.0}
  depth: {min: 0.2, max: 0.6}        # fraction of E lost at the centre, in (0, 1)
  plateau_fraction: {min: 0.0, max: 0.5}
