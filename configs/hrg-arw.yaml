# yaml-language-server: $schema=../gyrocalc/data/spec.schema.json
# A navigation-grade HRG read-out against the system engineer's angle random walk.
target:
  angle_random_walk: 0.01 deg/sqrt(h)   # of the case rotation: the white angle noise stays below N/sqrt(tau)
  tau_min: 1 s                          #   for every tau >= tau_min (sigma <= N sqrt(tau_min) / sqrt(3))
  angle: rotation
sensor:
  mode_number: 2
  angular_gain: 0.277
  frequency: 5 kHz              # the resonator's carrier
amplitude: {min: 100 mV, max: 200 mV}   # envelope at the pick-off
correlation: 0
front_end:
  gain: 20
  noise_density: 3 nV/sqrt(Hz)  # the pre-amplifier, referred to its input
adc:
  sample_rate: 200 kHz
  snr: 105 dB                   # datasheet, dBFS against a full-scale sine
readout:
  bandwidth: 200 Hz             # noise bandwidth of one estimate (400 estimates/s)
  demodulation: sine
