# Per-run spread for training data that must cover vehicles of one class, not one vehicle
# (dataset=train_mix: domain randomization, docs/training.md): the parameters of coaches,
# wagons or locomotives of one type scatter by about this much between designs and states
# (worn or new springs, payload distribution, retrofits). Not a manufacturing tolerance.
stiffness_fraction: 0.30   # primary and secondary springs: +-30 %
damping_fraction: 0.50     # primary and secondary dampers: +-50 %
mass_fraction: 0.15        # car body, bogie, axle masses (pitch inertias alike): +-15 %
wheelbase_fraction: 0.05   # wheelbase: +-5 % (2.4-2.6 m around 2.5 m)
