# A quick sweep for the tests of files, pipes and signals, which need a sweep's output
# but not the real quantiser's searches: configs/sweep-noise-floor.yaml above its quiet
# floors, 9 x 4 points (all but one infeasible; that one dithered by the noise).
target:
  angle_error: 0.01 deg
  level: 1 sigma
amplitude:
  min: 200 mV
  max: 2 V
noise_floor: -90 dB
noise_reference: full_scale
correlation: 0.2
adc:
  full_scale: 2.5 V
front_end:
  gain: 1
  bandwidth: 100 Hz
sweep:
  mode: grid
  noise_floor: {from: -90 dB, to: -98 dB, step: 1 dB}
  correlation: [0, 0.3, 0.6, 0.9]
