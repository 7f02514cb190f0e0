# Homogeneous track section: one soil per run, constant along the track.
defaults:
  - soil: nominal        # conf/profile/soil/: soil ranges and f1 band, shared
  - nuisance: default    # conf/profile/nuisance/: fouled ballast, hanging sleepers (or none)
  - _self_

kind: homogeneous
