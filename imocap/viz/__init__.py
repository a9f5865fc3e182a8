"""Pictures as PNG (matplotlib, :mod:`.plots`): skeleton frames, joint-angle curves, IMU signals and fusion
estimates; the ``imocap plot`` commands draw them.
"""
