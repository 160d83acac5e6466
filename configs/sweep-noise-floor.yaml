# yaml-language-server: $schema=../gyrocalc/data/spec.schema.json
# ADC bits and input-stage sensitivity against the front end's noise floor for four
# noise correlations, around the baseline's noise-floor limit (about -98 dBFS):
#   gyrocalc sweep configs/sweep-noise-floor.yaml -o rows.csv --plot bits.png
# The spec part is configs/hrg-baseline.yaml; its noise_floor is replaced by the sweep.
target:
  angle_error: 0.01 deg
  level: 1 sigma
amplitude:
  min: 200 mV
  max: 2 V
noise_floor: -100 dB
noise_reference: full_scale
correlation: 0.2
adc:
  full_scale: 2.5 V
front_end:
  gain: 1
  bandwidth: 100 Hz
sweep:
  mode: grid
  noise_floor: {from: -92 dB, to: -116 dB, step: 0.5 dB}
  correlation: [0, 0.3, 0.6, 0.9]
