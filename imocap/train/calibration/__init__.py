"""The two-tier calibration model of thesis §3.7 (Ours-I) and its ablation Model-II, in torch.

Per triad (gyroscope, accelerometer, magnetometer) of every sensor on one rigid board: five weak linear
learners (S⁻¹, b) initialise a tanh hidden layer, an LSTM(16) fuses them, a linear output gives the
calibrated reading and a second head its log-variance; fine-tuned with the kinematic constraints
(eq. 3.6, 3.8, 3.10) inside a Gaussian NLL (3.11); MC dropout at inference (3.12–3.13).

Modules: ``problem`` (the tensor interface: one triad of a board), ``two_tier_net`` (the network),
``constraints`` (the constraint residuals and the NLL), ``mc_dropout`` (inference with uncertainty),
``fine_tune`` (training, §3.7.6), ``distill`` (the net as a calibration file's S, b, σ), ``method`` (the
``imocap calibrate run --method two-tier|two-tier-ii`` entry).
"""

import os

# Training runs on one thread (fine_tune sets torch's); OpenMP's idle threads must not spin on a shared machine.
# Effective only when torch is first imported after this package.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
