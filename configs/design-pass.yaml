# yaml-language-server: $schema=../gyrocalc/data/spec.schema.json
# A chosen read-out for the baseline spec (configs/hrg-baseline.yaml): an 18-bit ADC
# behind a -104 dBFS front end, with 1 dB of margin on the angle error. All checks pass:
# `gyrocalc check configs/design-pass.yaml` exits 0.
target:
  angle_error: 0.01 deg
  level: 1 sigma
amplitude:
  min: 200 mV
  max: 2 V
noise_floor: -104 dB          # the spec's value; design.noise_floor below is what is checked
noise_reference: full_scale
correlation: 0.2
adc:
  full_scale: 2.5 V
front_end:
  gain: 1
  bandwidth: 100 Hz
design:
  adc_bits: 18
  noise_floor: -104 dB
  full_scale: 2.5 V
  margin: 1 dB
