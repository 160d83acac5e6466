# yaml-language-server: $schema=spec.schema.json
# Baseline HRG read-out: 0.01 deg (1 sigma) on the electrical angle over a 10:1
# amplitude range, across the seed's noise-floor range of interest (-70 to -110 dBFS).
target:
  angle_error: 0.01 deg
  level: 1 sigma
  angle: electrical
amplitude:
  min: 200 mV
  max: 2 V
noise_floor: {from: -70 dB, to: -110 dB, step: 5 dB}
noise_reference: full_scale
correlation: 0.2
channel_noise_ratio: 1
adc:
  full_scale: 2.5 V
  enob_loss: 0
  samples_per_estimate: 1
front_end:
  gain: 1
  bandwidth: 100 Hz
