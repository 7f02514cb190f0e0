# No defects at ballast or sleeper level: k_ba and k_sl factors are 1 everywhere.
fouled_ballast: null
hanging_sleepers: null
