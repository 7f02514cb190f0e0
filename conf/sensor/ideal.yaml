# The solver state at the output times: no filter, no noise, no range, no offset (docs/model.md section 5).
name: ideal
antialias: false              # no low-pass before decimation (a solver faster than the output aliases)
passband: 0.4                 # (unused without antialias)
stopband_db: 60.0             # (unused without antialias)
highpass_hz: null             # DC-coupled
noise_density_ms2_per_rthz: 0.0
range_ms2: null               # no clipping
gravity_offset: false         # reads the vertical acceleration a (not a + g)
