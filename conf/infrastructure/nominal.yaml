# Track infrastructure, paper Table 3 with one fix (docs/model.md): k_i,su = 257 kN/mm.
# One set (sleeper, ballast cylinder, subgrade cylinder) travels under each axle.
sleeper_mass_kg: 330.0
rail_mass_per_set_kg: 0.0             # rails belong to the sleeper body; add rail mass here if wanted
sleeper_length_m: 2.6                 # 2a
sleeper_width_m: 0.25                 # 2b
sleeper_spacing_m: 0.5                # L_sl
sleeper_stiffness_npm: 3.0e8          # k_i,sl (sleeper -> ballast), read per spring_basis
ballast_stiffness_npm: 4.5e8          # k_i,ba (ballast -> subgrade), read per spring_basis
spring_basis: per_rail                # per_rail: a set (two rails) gets 2 x k_i,sl and 2 x k_i,ba; per_set: 1 x
                                      # (per_rail reproduces the paper's f1/f_sim ~1.10 at 2 m; docs/model.md)
layer_damping_nspm: 37600.0           # C_i,l, every layer spring (per set)
ballast_height_m: 0.3
ballast_density_kgm3: 1500.0
subgrade_height_m: 3.0
subgrade_density_kgm3: 2000.0
subgrade_stiffness_npm: 2.57e8        # k_i,su; Eq 6 inverted gives the soil's G
poisson_ratio: 0.3
rail_head_radius_m: 0.3               # UIC60 rail head crown radius R300 (Hertz contact)
steel_youngs_modulus_pa: 2.1e11       # wheel and rail steel (Hertz contact)
steel_poisson_ratio: 0.3
contact_damping_nspm: 0.0             # wheel/rail damping per axle while in contact
rail_bending_stiffness_nm2: 6.42e6    # UIC60 rail, E I = 2.1e11 Pa x 3055 cm^4 (load spreading along the rail)
