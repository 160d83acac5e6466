# A sine read-out at 10 MSPS with a 6 kHz carrier and 10 estimates/s: M = 10^6 samples
# per estimate at an incoherent f0/f_s = 6e-4, one quiet noise floor at which the samples
# reach the clipping levels (the clipped arc's bound is needed).
target: {angle_error: 0.01 deg, level: 1 sigma, angle: electrical}
sensor: {frequency: 6 kHz}
amplitude: {min: 200 mV, max: 2 V}
noise_floor: -130 dB
noise_reference: full_scale
correlation: 0.2
adc: {full_scale: 2.5 V, sample_rate: 10 MHz}
readout: {estimate_rate: 10 Hz, demodulation: sine}
