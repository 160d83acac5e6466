# The read-out of sine-1e6.yaml at the most samples per estimate sine demodulation is
# modelled for (MAX_SINE_SAMPLES): 10 MHz / 2^24 = 0.59604644775390625 estimates/s,
# M = 2^24 = 16,777,216.
target: {angle_error: 0.01 deg, level: 1 sigma, angle: electrical}
sensor: {frequency: 6 kHz}
amplitude: {min: 200 mV, max: 2 V}
noise_floor: -130 dB
noise_reference: full_scale
correlation: 0.2
adc: {full_scale: 2.5 V, sample_rate: 10 MHz}
readout: {estimate_rate: 0.59604644775390625 Hz, demodulation: sine}
