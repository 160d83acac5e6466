# A gyrocalc spec, written by `gyrocalc init`: solve it with `gyrocalc solve gyrocalc.yaml`.
# Quantities take units ('0.01 deg', '200 mV', '-100 dB', '100 Hz'); a bare number is SI.
# Editor checks and completion: `gyrocalc schema -o spec.schema.json`, then put the line
#   # yaml-language-server: $schema=spec.schema.json
# at the top of this file. Every key: `gyrocalc schema` and the README's "The spec".

# The angle-accuracy target, per envelope estimate. Instead of angle_error (or beside it)
# a gyro noise target may be given: angle_noise_density, angle_white_noise,
# allan_deviation {value, tau}, angle_random_walk ('0.01 deg/sqrt(h)', from tau_min, 1 s by
# default) or rate_noise_density ('0.6 deg/h/sqrt(Hz)'); those need the read-out timing
# below, and the systematic terms are not allocated against them.
target:
  angle_error: 0.01 deg        # deg, arcmin, arcsec, rad, mrad, urad
  level: 1 sigma               # '3 sigma' or a two-sided coverage such as 0.9973
  angle: electrical            # or rotation: of the case, alpha = n K psi (sensor below)

sensor:
  mode_number: 2               # wave mode n (2 for a hemisphere)
  angular_gain: 0.277          # Bryan's factor K
  # frequency: 6 kHz           # the carrier f0 (read-out chain)

# The envelope amplitude of the carrier at the input stage: PEAK values (or write mVrms, Vpp).
amplitude:
  min: 200 mV
  max: 2 V

# The front end's noise per envelope estimate, in dB against noise_reference: one level,
# a list, or a range {from, to, step}; or give front_end.noise_density instead.
noise_floor: {from: -90 dB, to: -110 dB, step: 5 dB}
noise_reference: full_scale    # dBFS; or full_scale_sine, max_amplitude, min_amplitude, 1 V
correlation: 0.2               # of the two channels' noise, -1 < r < 1
channel_noise_ratio: 1         # s2/s1

adc:
  full_scale: 2.5 V            # peak input (default: front_end.gain x amplitude.max)
  enob_loss: 0                 # bits lost to non-idealities
  # sample_rate: 192 kHz       # read-out chain: with sensor.frequency and readout.bandwidth
  # snr: 98 dB                 # datasheet SNR, dBFS against a full-scale sine

front_end:
  gain: 1                      # V/V from pick-off to ADC input
  bandwidth: 100 Hz            # noise bandwidth of one estimate (drop it with the read-out chain)
  # noise_density: 20 nV/sqrt(Hz)   # input-referred, instead of noise_floor (needs the read-out chain)

# The read-out chain, sample by sample: uncomment sensor.frequency, adc.sample_rate and
# the readout block (and drop front_end.bandwidth, the estimate's bandwidth is then
# readout.bandwidth); front_end.noise_density may then replace noise_floor.
# readout:
#   bandwidth: 100 Hz          # noise bandwidth B of one estimate, 2 B estimates per second
#   demodulation: sine         # or crest: two samples per period at the crests

# Systematic terms to budget beside the noise (skew and aperture_jitter need sensor.frequency);
# `gyrocalc solve` then gives each term's allowed size, `gyrocalc check` checks a design's.
# systematics:
#   share: 0.5                 # of the target's variance, for the terms listed
#   gain_mismatch: {calibrated: true}   # trimmed: the requirement is on the residual
#   offset: {}
#   phase_error: {quadrature: 1 %}
#   inl: {}
