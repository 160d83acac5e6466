# yaml-language-server: $schema=../gyrocalc/data/spec.schema.json
# A navigation-grade target on the case rotation angle: 10 arcsec with 99.73 %
# coverage. For a mode-2 hemisphere (Bryan factor K = 0.277) the electrical angle
# moves n K = 0.554 times the case rotation, so the electrical target is 5.54 arcsec.
target:
  angle_error: 10 arcsec
  level: 0.9973
  angle: rotation
sensor:
  mode_number: 2
  angular_gain: 0.277
amplitude:
  min: 500 mV
  max: 1 V
noise_floor: [-100 dB, -105 dB, -110 dB, -115 dB, -120 dB]
noise_reference: full_scale
correlation: 0.1
adc:
  full_scale: 2.5 V
  enob_loss: 1.5
  samples_per_estimate: 16
front_end:
  gain: 2
  bandwidth: 50 Hz
