# yaml-language-server: $schema=../gyrocalc/data/spec.schema.json
# A design that does NOT meet the baseline spec: a front end of 2 uV/sqrt(Hz)
# input-referred over 100 Hz (20 uV rms) with a 14-bit ADC. The quantisation noise exceeds
# the angle budget, and the analog noise is far below LSB/2, so the quantiser is not
# dithered: `gyrocalc check configs/design-fail.yaml` exits 1 with angle_error
# failing (clipping and linear_model pass): the real quantiser, 1.8 times LSB/sqrt(12).
target:
  angle_error: 0.01 deg
  level: 1 sigma
amplitude:
  min: 200 mV
  max: 2 V
noise_floor: -100 dB          # the spec's value; design.noise_density below is what is checked
noise_reference: full_scale
correlation: 0.2
adc:
  full_scale: 2.5 V
front_end:
  gain: 1
  bandwidth: 100 Hz
design:
  adc_bits: 14
  noise_density: 2 uV/sqrt(Hz)
